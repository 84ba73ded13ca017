"""warp_quad: multi-agent RL with Riemannian motion policies for ANYmal C on Newton and Warp."""

__version__ = "0.1.0"
