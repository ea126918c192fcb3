"""swarmjoco: Tuci, Ampatzis, Vicentini & Dorigo (2008) rebuilt in MuJoCo."""

__version__ = "0.1.0"
