#version 450 core
// Scene3D: geometry pass (Bavoil & Sainz 2008, "Scene3D").
layout(location = 0) in vec3 in_position;
uniform mat4 u_model_view;
uniform mat4 u_projection;
out vec3 v_eye;
void main() {
    vec4 eye = u_model_view * vec4(in_position, 1.0);
    v_eye = eye.xyz;
    gl_Position = u_projection * eye;
}
