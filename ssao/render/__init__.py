"""The frame: the GL context (context), shader loading and hot reload's compile (shaders),
settings and their presets (settings, presets/), the whitepaper's constants and projection
(constants), one module per pass (passes/), the AO stage (ao_stage), the Renderer (pipeline)
and the array API (api).

Depends on scene, images and errors.
"""
