"""The work behind the ``conesim`` verbs: crop datasets, CNN training, classifier and
detection evaluation, seed sweeps. Each module is a library the CLI wing
(:mod:`conesim.cli`) calls; none of them parses arguments or prints tables."""
