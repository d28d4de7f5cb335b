"""The ``suspension-eval`` subcommands, one module each: ``add_parser`` builds its subparser, ``run`` runs it.

:mod:`~suspension.evaluation.commands.flags` holds the flags several subcommands
share, :mod:`~suspension.evaluation.commands.common` what they do alike (the
checks, the errors, the episodes run); :mod:`suspension.evaluation.cli` puts the
subcommands under one parser.
"""
