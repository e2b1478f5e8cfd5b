"""Design tools above the sweep: ``tune`` (search a controller file's ``[tune]`` space on a
training sweep) and ``compare`` (controllers on a held-out sweep, paired IAE ratios); see
``docs/tuning.md``."""
