"""GLSL sources, shipped as package data (ssao.glsl)."""
