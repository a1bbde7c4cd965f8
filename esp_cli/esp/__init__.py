"""The ESP: desired values, LQR, the variants and their brake allocation, and its parameters (``params``)."""
