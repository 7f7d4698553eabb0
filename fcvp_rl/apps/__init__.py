"""One module per ``fcvp-rl`` subcommand: ``run(cfg)`` turns the composed config into
calls of the library and files. Imported only by :mod:`fcvp_rl.cli`."""
