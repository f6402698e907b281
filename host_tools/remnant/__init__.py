"""remnant: host tools and simulated plant for remnant control of hysteretic deformable mirrors."""

__version__ = "0.1.0"
