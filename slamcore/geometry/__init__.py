"""Geometry: quaternions and rigid transforms (numpy), SO(3)/SE(3) maps and rays (torch),
pinhole intrinsics, Umeyama alignment."""
