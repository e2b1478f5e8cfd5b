"""wdr-control: heading-control design toolkit for wave driven robots (Li et al. 2019 model)."""

__version__ = "0.1.0"
