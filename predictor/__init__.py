"""predictor: motion codes from demo videos with the paper's two-stream I3D, noun vectors
and five classifier heads."""

__version__ = "0.1.0"
