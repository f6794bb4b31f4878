"""guardian: risk-triggered, bio-inspired self-preservation for autonomous ground rovers."""

__version__ = "0.1.0"
