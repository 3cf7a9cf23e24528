#version 450 core
// Scene3D: geometry pass (Bavoil & Sainz 2008, "Scene3D").
layout(location = 0) in vec3 in_position;
uniform mat4 u_model_view;
uniform mat4 u_projection;
out vec3 v_eye;
#ifdef MATERIALS
// Materials (ssao.scene.materials): linear RGBA base colour x vertex colour, texture coordinates.
layout(location = 1) in vec4 in_color;
layout(location = 2) in vec2 in_uv;
out vec4 v_color;
out vec2 v_uv;
#endif
#ifdef VERTEX_NORMALS
// World-space vertex normals for the colour's shading (0: flat); the view is rigid, so its
// rotation turns them to eye space.
layout(location = 3) in vec3 in_normal;
out vec3 v_normal;
#endif
#ifdef NORMAL_MAP
layout(location = 4) in vec4 in_tangent;
layout(location = 5) in vec2 in_normal_uv;
out vec4 v_tangent;
out vec2 v_normal_uv;
#endif
#ifdef OCCLUSION_MAP
layout(location = 6) in vec2 in_occlusion_uv;
out vec2 v_occlusion_uv;
#endif
void main() {
    vec4 eye = u_model_view * vec4(in_position, 1.0);
    v_eye = eye.xyz;
#ifdef MATERIALS
    v_color = in_color;
    v_uv = in_uv;
#endif
#ifdef VERTEX_NORMALS
    v_normal = mat3(u_model_view) * in_normal;
#endif
#ifdef NORMAL_MAP
    v_tangent = vec4(mat3(u_model_view) * in_tangent.xyz, in_tangent.w);
    v_normal_uv = in_normal_uv;
#endif
#ifdef OCCLUSION_MAP
    v_occlusion_uv = in_occlusion_uv;
#endif
    gl_Position = u_projection * eye;
}
