"""Point cloud networks in pure torch: PointNet++ set abstraction and feature propagation."""
