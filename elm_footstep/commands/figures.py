"""The paper's Fig. 3 (training data on torso v_y vs foothold y, the IP rule's line, the learned map's
curves) and Fig. 2 (one push: base policy vs optimised footholds, top view and rendered frames) for a
finished campaign directory (what ``train`` writes next to the model); see :mod:`elm_footstep.figures`.
"""
from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--campaign", required=True, help="a campaign directory (elm-footstep train --out)")
    parser.add_argument("--out", default=None, help="where the PNGs go (default: the campaign directory)")
    parser.add_argument("--model", default=None, help="the learned map of Fig. 3 (default: the campaign's model.slfn)")
    parser.add_argument("--case", type=int, default=None,
                        help="Fig. 2's case index (default: the case whose optimisation gained most)")
    parser.add_argument("--max-bags", type=int, default=60, help="bags read for Fig. 3 (default 60, evenly chosen)")
    parser.add_argument("--no-frames", action="store_true", help="no rendered frames (Fig. 2's top view only)")


def run(args: argparse.Namespace) -> int:
    from elm_footstep.figures import write_campaign_figures

    try:
        done = write_campaign_figures(args.campaign, args.out, args.model, args.case, frames=not args.no_frames,
                                      max_bags=args.max_bags)
    except (ValueError, FileNotFoundError) as exc:
        print(f"elm-footstep figures: {exc}", file=sys.stderr)
        return 2
    for note in done.notes:
        print(note)
    print(f"Fig. 2 case: {done.case_index}")
    for p in done.paths:
        print(f"wrote {p}")
    return 0
