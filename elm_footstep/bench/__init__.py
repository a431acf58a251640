"""Benchmarks of `elm-footstep bench` (one module each: ``add_arguments`` and ``run``)."""
