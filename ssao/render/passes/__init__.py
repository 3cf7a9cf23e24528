"""One module per render pass, each with its own shader in glsl/."""
