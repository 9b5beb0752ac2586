"""Launch helpers: the actions the launch files share, and ``ssmr_demo``."""
