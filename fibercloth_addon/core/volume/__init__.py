"""Fiber volumes (no bpy): voxelized extinction statistics, transmittance laws,
OpenVDB files, and a volume's look and light matched to its fibers."""
