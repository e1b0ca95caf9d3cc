"""Instantiation of keyframe descriptions: variables, backends, the two-stage 2D -> 3D pipeline."""
