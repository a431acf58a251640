"""Subcommands of `elm-footstep` (one module each: ``add_arguments`` and ``run``)."""
