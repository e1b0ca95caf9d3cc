"""Exports of an instantiated snippet: keyframe pictures and the GIF, the browser viewer, glTF."""
