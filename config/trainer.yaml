# The offline trainer: campaign presets and the node's own parameters.
#   ros2 run elm_footstep trainer --ros-args --params-file config/trainer.yaml -p preset:=tiny -p out:=/tmp/campaign
#   elm-footstep train --preset tiny --out /tmp/campaign        (the CLI reads the same presets)
# Every preset key is a field of elm_footstep.trainer.presets.TrainerPreset (units in the names,
# its protocol block one of elm_footstep.protocol.ProtocolParameters: the cases it draws;
# impulses in kg m/s); a key left out takes the dataclass default.
/**:
  ros__parameters:
    preset: tiny            # tiny | small | medium | medium_wide | medium_tuned | medium_tuned_budget | medium_tuned_restarts | medium_tuned_robust | medium_tuned_repeat | medium_tuned_all | medium_narrow | medium_tuned_quiet | medium_tuned_dagger | medium_tuned_dagger2 | medium_tuned_ensemble | go1 | go1_gated | medium_robust | small_refine | paper | paper_tuned | paper_tuned_half
    out: ""                 # campaign directory (required)
    workers: 0              # local worker processes; 0 = os.cpu_count()
    scheduler: ""           # Dask scheduler tls://HOST:PORT (or tcp://: unencrypted, trusted networks only); "" = local pool
    tls_ca_file: ""         # tls:// scheduler: the CA (PEM) that signed the scheduler's, workers' and this node's certificates
    tls_cert: ""            # this node's client certificate (PEM)
    tls_key: ""             # its private key (PEM; "" if tls_cert holds it)
    seed: 1                 # campaign seed (the evaluation protocol uses seed 0 by default: different cases)
    with_bags: ""           # earlier campaign directories to fit on as well, comma-separated (the CLI's --with-bags)
    diagnostics_period_s: 1.0
    # sparsify_threshold: minimum Mahalanobis distance (in standard deviations of the training states)
    # between kept states; measured on 4 tiny bags (10,526 window tuples): 0.3 keeps 32 %, 0.5 19 %,
    # 1.0 8 %; more bags fill the space, so the same threshold keeps a smaller share. Calibrate paper's
    # to ~60,000 tuples from the dataset line of the summary. sparsify_average: true gives each kept state
    # the mean target of the states it stands for (those nearest to it) instead of its own: a local average
    # over the optimiser's per-case noise (default false; a fit key: refit finished bags with it).
    presets:
      # keys not given take the TrainerPreset defaults (e.g. sigma_cold_m 0.02, sigma_warm_m 0.01,
      # correction_penalty 200 per m^2, correction_bound_m 0.15, min_improvement 0.002)
      # tests: end to end in well under 2 min on 2 cores (4 cases, 2 waves, short optimisations)
      tiny:
        n_cases: 4
        use_failed_cases: true  # tests: a micro campaign may have a single optimisation that stayed up
        protocol:
          duration_s: 2.0
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 1.0
        popsize: 4
        max_evals: 9
        patience_generations: 2
        wave_size: 2
        neighbours: 2
        sparsify_threshold: 0.5
        test_fraction: 0.25
        n_sigmoid: 300
        n_kernels: 40
        eval_cases: 4
      # under an hour on 2 cores: 128 cases x <= 64 rollouts of 4.5 s + 128 bags, then an 8,000-kernel pool.
      # impulse_scale 3: the calibrated protocol the policy is evaluated on (elm_footstep/evaluation.py);
      # sigma_cold_m 0.04: on 6 IP failures of this distribution, 0.02 / 0.05 rescued 5 of 6 alike,
      # 0.05 reached lower costs on 2 of them
      small:
        n_cases: 128
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        # 200 per m^2 left CMA-ES's sampling noise in the solutions (43 mm RMS corrections, 14 of 96
        # cases at exactly zero): 20,000 makes a 3 cm correction pay 18 cost units
        correction_penalty: 20000.0
        # corrections a state -> foothold model can learn: keep only the vectors that pay (1 %), and
        # 4 vectors (the pair swinging at the push and the next pair) instead of 6 -- with 6 and no
        # pruning the fitted model was no better than the IP rule even on its own training cases
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # `small` with 320 cases (about 30 min on 2 cores): more campaigns of it, each fitted with the bags of
      # the earlier ones (--with-bags), made the model shipped before medium_tuned's (docs/results.md)
      medium:
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # `medium` around a wider stance: every base foothold 12 cm outward (base_outward_m), CMA-ES's
      # corrections on top, and the model learns both (the ip_correction targets carry the offset).
      # 12 cm from a sweep of the base over 300 training-distribution cases (seed 21, not an
      # evaluation seed), mean eq. (9) cost over all cases (failures included):
      #   elm-footstep evaluate --policy ip-wide:X --impulses 300 --seed 21 --impulse-scale 3
      #   X = 0: 6,641 (36.3 % fell), 0.04: 5,242 (21.7 %), 0.08: 4,825 (19.7 %), 0.12: 4,104 (13.0 %),
      #   0.16: 4,117 (14.0 %)
      medium_wide:
        base_outward_m: 0.12
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # `medium_wide` around a tuned base rule: the IP rule's forward / lateral gains and the stance's
      # outward and fore / hind forward offsets (sim_bridge.StanceOffsetPolicy on the IP rule). An
      # exploratory CMA-ES over such a rule (mean eq. (9) cost of 128 cases of seed 21) pointed to lower
      # gains and a longer stance; the numbers come from this grid on two other training seeds (300 cases
      # each, impulses x3; failures / mean cost of successes / mean cost of all cases):
      #   elm-footstep evaluate --policy ip-stance:OUT:FWD_FORE:FWD_HIND:K_X:K_Y --impulses 300 --seed S --impulse-scale 3
      #   ip-stance:                   seed 22              seed 23
      #   0.12:0:0:1.1:1.1 (medium_wide) 10.3 % 2706 3696   13.3 % 2639 3979
      #   0.12:0.015:-0.025:1.0:0.95     10.7 % 2528 3599   11.7 % 2542 3724
      #   0.14:0.015:-0.025:1.0:0.95      8.7 % 2526 3422   12.7 % 2457 3761
      #   0.14:0.015:-0.025:0.9:0.85      9.0 % 2503 3407   11.7 % 2439 3654
      #   0.14:0.03:-0.05:1.0:0.95        8.7 % 2600 3460    8.3 % 2560 3410
      #   0.16:0.015:-0.025:1.0:0.95      6.7 % 2518 3195   10.3 % 2470 3540
      #   0.16:0.015:-0.025:0.9:0.85      7.7 % 2461 3245    9.3 % 2458 3427
      #   0.16:0.025:-0.035:0.9:0.85      7.0 % 2487 3184   10.3 % 2446 3508
      #   0.18:0.015:-0.025:0.9:0.85      4.3 % 2474 2899    9.3 % 2441 3405   <- this preset
      #   0.18:0.015:-0.025:0.8:0.75      5.3 % 2476 3002   10.3 % 2406 3515
      #   0.18:0.03:-0.05:0.9:0.85        6.0 % 2501 3098    6.3 % 2543 3186
      #   0.20:0.015:-0.025:0.9:0.85      3.7 % 2490 2859    6.7 % 2458 3160
      # (on seed 23 also 0.12:0.03:-0.05:1.0:0.95 9.7 % 2614, 0.12:0.015:-0.025:0.9:0.85 12.7 % 2498,
      # 0.12:0.015:-0.025:1.1:1.1 10.0 % 2655). 0.18 m: cheaper successes than 0.20 m on both seeds, away
      # from the 0.2 m bound of base_outward_m; `--policy ip-base:medium_tuned` evaluates exactly this base.
      # The shipped search, `elm-footstep tune-base --cases 128 --seed 21 --generations 9 --validate-cases 300
      # --validate-seed 22` (1,138 s on 2 cores), goes the same way: CMA-ES's mean ip-stance:0.2:0.048:-0.052:0.93:1.26
      # gives on seed 22 2.3 % 2765 2996 (this preset's rule: 4.3 % 2474 2899): fewer falls, dearer successes.
      medium_tuned:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        # the model learns the corrections on top of this base, and the policy adds the base back (the
        # fore / hind offsets are no function of the features; as ip_correction: 20.6 mm test error)
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # medium_tuned with the paper's per-case budget (<= 300 rollouts) and everything else the same: the same
      # 4 correction vectors over the same 2.5 s, on the same cases at the same seed; does a better-optimised
      # optimum teach more? (docs/results.md, 2026-12-18)
      medium_tuned_budget:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 300
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # medium_tuned_budget with up to 3 CMA-ES restarts where a case's search stalls (IPOP: from the best
      # sample so far, the population doubled each time) until the 300 rollouts are spent. bench optimise (12
      # cases of seed 31, 2026-12-25): repeatability 0.58 (vector 1: 0.41) against 0.71 (0.71) for the same
      # budget spent in one search (patience_generations 40) and 0.74 for medium_tuned_budget
      medium_tuned_restarts:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 300
        patience_generations: 5
        restarts: 3
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # medium_tuned with optima that repeat better: each candidate costed on the case and 3 copies (impulse
      # +-10 %, onset +-10 ms) and only the two swings under way at the push corrected (the later vectors'
      # optima were noise: bench optimise's repeatability_ratio_vector3/4 0.8-1.0); on the same cases at the
      # same seed as medium_tuned, up to 100 candidates a case. bench optimise (12 cases of seed 31):
      # repeatability 0.57 against medium_tuned's 0.78, neighbour consistency 0.18 against 0.07
      # (docs/results.md, 2026-12-18)
      medium_tuned_robust:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        robust_variants: 4
        robust_impulse_frac: 0.1
        robust_time_s: 0.01
        n_events: 2
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 100
        patience_generations: 8
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # medium_tuned at the setting whose optima repeat best (bench optimise, 12 cases of seed 31:
      # repeatability 0.47, the target <= 0.5 met): each candidate costed on the case and 3 copies (impulse
      # +-5 %, onset +-5 ms), the two swings under way at the push corrected, up to 200 candidates a case,
      # 12 generations of patience; the same cases at the same seed as medium_tuned (docs/results.md, 2026-12-25)
      medium_tuned_repeat:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        robust_variants: 4
        robust_impulse_frac: 0.05
        robust_time_s: 0.005
        n_events: 2
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 200
        patience_generations: 12
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # medium_tuned on pushes from every horizontal direction (protocol directions: all; the same magnitudes,
      # commands and onsets at the same seed, each impulse turned to a direction of its own): does training
      # on the directions the paper's half-plane leaves to the mirror help against them? It did not
      # (docs/results.md, 2026-12-18: 6.0 % against the shipped model's 4.2 % on tuning seed 23, every direction)
      medium_tuned_all:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
          directions: all
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # medium_tuned around the narrower stance that stays inside the nominal walking bounds (outward 10 cm,
      # the same fore / hind offsets and gains: 1.02 x standing, 1.05 x walking against the IP rule, 14.8 % of
      # tuning seed 23's pushes against the best rule's 10.8 %; docs/results.md, "The stance against the
      # walking bounds"): can learned corrections on a base that walks as cheaply as the IP rule beat the best rule?
      medium_narrow:
        base_outward_m: 0.10
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # medium_tuned with every rollout behind the shipped StarlETH policy's quiet stance and gate (the 14 cm
      # stance until the velocity error passes 0.25-0.35 m/s: optimise_behind_gate), the same 320 cases: the
      # shipped corrections were optimised around the 18 cm base the robot has not yet stepped to when pushed;
      # these are optimised, and recorded, where the gate hands over (docs/results.md)
      medium_tuned_quiet:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
        quiet_rule: ip-stance:0.14:0.01:-0.015:0.9:0.85
        quiet_gate_mps: [0.25, 0.35]
        optimise_behind_gate: true
      # one DAgger-style round around the StarlETH policy shipped until 2026-12-25 as it ran (base_model: the
      # medium_tuned network, kept as config/models/starleth_footholds_medium_tuned.slfn: its corrections x its
      # card's gain 2, added to its base rule; behind its quiet stance and gate), on medium_tuned's cases: the
      # states the learned policy visits, where the imitated optima came from the base rule's. Each case's
      # corrections are optimised on top of the policy's footholds, and the network learns the whole correction
      # to the base rule the base model's card names (base_correction around a base_model:
      # trainer.pipeline.base_correction_rule). Run from the repository root (base_model is read relative to
      # the working directory; the manifest records its sha256 and refuses to resume around another file):
      #   elm-footstep train --preset medium_tuned_dagger --out runs/dagger5 --seed 5
      #   elm-footstep tune-gain runs/dagger5/model.slfn --out runs/dagger5_gain --gains 1 0.75 1.25 1.5 2 \
      #       --quiet-gate 0.25 0.35 --quiet-rule ip-stance:0.14:0.01:-0.015:0.9:0.85
      medium_tuned_dagger:
        base_model: config/models/starleth_footholds_medium_tuned.slfn
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
        quiet_rule: ip-stance:0.14:0.01:-0.015:0.9:0.85
        quiet_gate_mps: [0.25, 0.35]
        optimise_behind_gate: true

      # the second round: around the first round's policy (its model at the gain tune-gain chose, behind the
      # same gate), on new cases (seed 6), fitted on both rounds' bags (both measure their targets from the
      # same base rule, so each bag teaches the whole correction its policy applied plus its case's):
      #   elm-footstep train --preset medium_tuned_dagger2 --out runs/dagger6r2 --seed 6 --with-bags runs/dagger5
      #   elm-footstep tune-gain runs/dagger6r2/model.slfn --out runs/dagger6r2_gain --gains 1 0.75 1.25 1.5 2 \
      #       --quiet-gate 0.25 0.35 --quiet-rule ip-stance:0.14:0.01:-0.015:0.9:0.85
      medium_tuned_dagger2:
        base_model: runs/dagger5_gain/model.slfn
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
        quiet_rule: ip-stance:0.14:0.01:-0.015:0.9:0.85
        quiet_gate_mps: [0.25, 0.35]
        optimise_behind_gate: true
      # medium_tuned's campaign fitted as an ensemble of 8 OP-ELM fits of 800 kernels (pool seeds seed, seed + 1000,
      # ...; elm_footstep.opelm.average_models): only fit fields differ, so `train --preset medium_tuned_ensemble
      # --out DIR` on a finished medium_tuned campaign refits its bags (docs/results.md, 2026-12-25)
      medium_tuned_ensemble:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 320
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 800
        ensemble: 8
        eval_cases: 0
      # Unitree Go1 (config/robots/go1): medium_tuned's campaign around Go1's own tuned base rule, on Go1's
      # push protocol (its robot.yaml: the paper's impulses x the mass ratio 0.49, x 2.5 calibrated on seed 41,
      # docs/robots.md). The base: `elm-footstep tune-base --robot go1 --cases 128 --seed 42 --generations 9
      # --start 0.06 0 0 1.1 1.1 --validate-cases 200 --validate-seed 43` (695 s on 2 cores): CMA-ES's best
      # sample ip-stance:0.1013:0.01158:-0.03494:0.7978:0.7888 fails 3.5 % of seed 43's 200 cases (its mean
      # 4.0 %, the start 0.06:0:0:1.1:1.1 17.0 %); rounded here.
      go1:
        robot: go1
        base_outward_m: 0.10
        base_forward_m: [0.012, -0.035]
        base_gain: [0.8, 0.79]
        target: base_correction
        n_cases: 320
        protocol:
          duration_s: 5.0
        sigma_cold_m: 0.03
        sigma_warm_m: 0.015
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
        # while undisturbed the shipped policy walks with the base rule without its fore / hind offsets (they
        # cost walking, not pushes), handing over to the model as a push raises the velocity error from 0.35
        # to 0.7 m/s (undisturbed walking stays below 0.31 m/s up to 1.0 m/s): docs/robots.md
        quiet_rule: ip-stance:0.1:0:0:0.8:0.79
        quiet_gate_mps: [0.35, 0.7]
      # go1 with every rollout of the campaign behind that quiet rule and gate, as the shipped policy runs the
      # model (optimise_behind_gate): the corrections are optimised, and recorded, where the gate hands over
      go1_gated:
        robot: go1
        base_outward_m: 0.10
        base_forward_m: [0.012, -0.035]
        base_gain: [0.8, 0.79]
        target: base_correction
        n_cases: 320
        protocol:
          duration_s: 5.0
        sigma_cold_m: 0.03
        sigma_warm_m: 0.015
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
        quiet_rule: ip-stance:0.1:0:0:0.8:0.79
        quiet_gate_mps: [0.35, 0.7]
        optimise_behind_gate: true
      # the paper's setting around the plain IP rule (undisturbed, the IP rule's footholds), with optima a
      # state -> foothold map can learn: each candidate costed on the case and 3 copies with the impulse
      # +-5 % and its onset +-5 ms (robust_variants; bench optimise on 12 cases of seed 31: repeatability
      # ratio 0.64 against 0.78 for medium_tuned's single-case objective, neighbour consistency 0.18 against
      # 0.07; on 30 cases around the IP rule, though, 0.91: docs/results.md), and 80 undisturbed cases
      # (standing and trotting across the command range) beside 240 pushes. Seed 12: per case 56 of 58 IP
      # failures rescued, the fitted map no better than the IP rule (docs/results.md)
      medium_robust:
        n_cases: 240
        undisturbed_cases: 80
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        robust_variants: 4
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # one DAgger-style round after `small`: the same campaign around small's model (base_model), whose
      # states are the ones the learned policy visits; fitted on both campaigns' bags:
      #   elm-footstep train --preset small --out runs/small
      #   elm-footstep train --preset small_refine --out runs/small_refine --seed 2 --with-bags runs/small
      # (base_model is read relative to the working directory)
      small_refine:
        base_model: runs/small/model.slfn
        n_cases: 128
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 4
        events_before_impact: 2
        opt_duration_s: 2.5
        popsize: 8
        max_evals: 64
        patience_generations: 5
        wave_size: 8
        neighbours: 3
        sparsify_threshold: 0.75
        test_fraction: 0.15
        n_sigmoid: 8000
        n_kernels: 500
        eval_cases: 0
      # the paper: 880 trajectories -> ~60,000 tuples, 30,000 linear + sigmoid kernels -> 1,000; and 88
      # undisturbed cases (standing and trotting), so the map learns what to do when nothing happens
      paper:
        n_cases: 880
        undisturbed_cases: 88
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        n_events: 8
        events_before_impact: 2
        opt_duration_s: 5.0
        popsize: 10
        max_evals: 300
        patience_generations: 5
        wave_size: 32
        neighbours: 4
        sparsify_threshold: 1.0
        test_fraction: 0.1
        n_sigmoid: 30000
        n_kernels: 1000
        eval_cases: 0
      # the paper's budget (8 correction vectors over the whole 5 s, <= 300 rollouts, 4 neighbours) around
      # medium_tuned's base rule, with the medium presets' correction penalty and pruning (the optima that
      # beat random corrections around that base), sparsified to about the paper's 60,000 tuples
      # (threshold 1.7 kept 61,493 of paper's 3,626,266 window tuples)
      paper_tuned:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 880
        undisturbed_cases: 88
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 8
        events_before_impact: 2
        opt_duration_s: 5.0
        popsize: 10
        max_evals: 300
        patience_generations: 5
        wave_size: 32
        neighbours: 4
        sparsify_threshold: 1.7
        test_fraction: 0.1
        n_sigmoid: 30000
        n_kernels: 1000
        eval_cases: 0
      # paper_tuned at half the cases (440 pushes + 44 undisturbed; about 1 h on 2 cores): the same per-case
      # budget around the same base, set beside medium_tuned (320 cases, 4 vectors over 2.5 s, <= 64 rollouts)
      paper_tuned_half:
        base_outward_m: 0.18
        base_forward_m: [0.015, -0.025]
        base_gain: [0.9, 0.85]
        target: base_correction
        n_cases: 440
        undisturbed_cases: 44
        protocol:
          impulse_scale: 3.0
          duration_s: 5.0
        sigma_cold_m: 0.04
        sigma_warm_m: 0.02
        correction_penalty: 20000.0
        prune_tolerance: 0.01
        n_events: 8
        events_before_impact: 2
        opt_duration_s: 5.0
        popsize: 10
        max_evals: 300
        patience_generations: 5
        wave_size: 32
        neighbours: 4
        sparsify_threshold: 1.7
        test_fraction: 0.1
        n_sigmoid: 30000
        n_kernels: 1000
        eval_cases: 0
