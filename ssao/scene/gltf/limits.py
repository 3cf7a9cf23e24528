"""Limits on what a glTF file may make ssao allocate. Every reader looks them up as
``limits.NAME`` at call time, so a test (or a caller with bigger machines) can change them."""

MAX_FILE_BYTES = 1 << 30          # a .glb or .gltf file
MAX_JSON_BYTES = 64 << 20         # its JSON (a .gltf with data URIs counts them)
MAX_JSON_DEPTH = 64               # glTF itself needs about 8 levels
MAX_DATA_URI_BYTES = 64 << 20     # one decoded data: URI
MAX_BUFFER_BYTES = 1 << 30        # one buffer, and all buffers a scene reads
MAX_DECODED_BYTES = 1 << 30       # all meshopt/Draco-decoded bufferViews and attributes together
MAX_VERTICES = 20_000_000         # in the flattened scene, instances counted
MAX_TRIANGLES = 20_000_000
MAX_NODES = 100_000               # reachable from the scene
MAX_INSTANCES = 1_000_000         # EXT_mesh_gpu_instancing instances, all nodes together
MAX_PRIMITIVES = 100_000
MAX_TEXTURE_SIDE = 16384          # pixels, one side of one texture image
MAX_TEXTURE_PIXELS = 64 << 20     # one texture image
MAX_TEXTURES_PIXELS = 256 << 20   # all texture images a scene uses
MULTI_DOT_DEPTH = 8
