"""A renderer refshade did not write: a Phong sphere drawn here by OpenGL (moderngl on Mesa's
llvmpipe, per-fragment Phong in GLSL, f32), measured with refshade.compare against
refshade's reference of the same scene built from the same arrays.

The tolerance is derived, not fitted: both evaluate I = ka*Ia + kd*Ip*max(0, N.L)
+ ks*Ip*max(0, R.V)^n with the same interpolated vertex normals (perspective-correct in GL,
barycentric at the ray's hit in refshade: the same function), so inside the silhouette they
differ by f32 rounding: the specular power amplifies a relative error e of R.V by n, and
GLSL's pow is exp2(n log2 x) with a relative error of a few ulp of its argument, so
|dI| <= ks*Ip*n*k*eps32 = 0.4 * 1 * 20 * 100 * 1.19e-7 = 9.5e-5 with k = 100 ulp covering every
step (the diffuse and ambient terms add a few ulp of I <= 1.3): we assert 1e-4. On this machine
(Mesa 22.3 llvmpipe) the largest difference inside is 4.6e-6 and the median 6e-8. On the
silhouette, where coverage may differ by a pixel, only a pixel-count bound (here no pixel
differs).
"""

import os

import numpy as np
import pytest

import refshade

moderngl = pytest.importorskip("moderngl") if not os.environ.get("CI") else __import__("moderngl")

W, H = 256, 192
EYE, TARGET, UP = np.array([0.3, 0.8, 3.2]), np.zeros(3), np.array([0.0, 1.0, 0.0])
FOV_Y, NEAR, FAR = 40.0, 0.1, 20.0
LIGHT, IP, IA = np.array([2.0, 3.0, 4.0]), 1.0, 0.2
KA, KD, KS, N = np.array([0.2, 0.2, 0.2]), np.array([0.7, 0.4, 0.2]), np.array([0.4, 0.4, 0.4]), 20.0


def uv_sphere(segments=64, rings=32):
    """A UV sphere of radius 1: positions, outward unit normals (exact), CCW triangles."""
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, segments + 1)
    t, p = np.meshgrid(th, ph, indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    faces = []
    for i in range(rings):
        for j in range(segments):
            a, b = i * (segments + 1) + j, (i + 1) * (segments + 1) + j
            if i > 0:
                faces.append([a, b, a + 1])
            if i < rings - 1:
                faces.append([a + 1, b, b + 1])
    return v, v.copy(), np.array(faces)


def look_at(eye, target, up):
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = r, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg, aspect, near, far):
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2)
    return np.array([[f / aspect, 0, 0, 0], [0, f, 0, 0],
                     [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
                     [0, 0, -1, 0]])


VS = """#version 330
uniform mat4 mvp;
in vec3 pos; in vec3 nrm;
out vec3 p; out vec3 n;
void main() { p = pos; n = nrm; gl_Position = mvp * vec4(pos, 1.0); }
"""
FS = """#version 330
uniform vec3 eye, light, ka, kd, ks; uniform float ip, ia, shin;
in vec3 p; in vec3 n;
out vec4 colour;
void main() {
    vec3 N = normalize(n), L = normalize(light - p), V = normalize(eye - p);
    float nl = dot(N, L);
    vec3 I = ka * ia;
    if (nl > 0.0) {
        vec3 R = 2.0 * nl * N - L;
        I += ip * (kd * nl + ks * pow(max(dot(R, V), 0.0), shin));
    }
    colour = vec4(I, 1.0);
}
"""


def gl_phong(v, nrm, f):
    os.environ.setdefault("LIBGL_ALWAYS_SOFTWARE", "1")
    ctx = moderngl.create_standalone_context(backend="egl", require=330)
    prog = ctx.program(vertex_shader=VS, fragment_shader=FS)
    mvp = perspective(FOV_Y, W / H, NEAR, FAR) @ look_at(EYE, TARGET, UP)
    prog["mvp"].write(mvp.T.astype("f4").tobytes())
    for name, val in [("eye", EYE), ("light", LIGHT), ("ka", KA), ("kd", KD), ("ks", KS)]:
        prog[name].value = tuple(float(x) for x in val)
    prog["ip"].value, prog["ia"].value, prog["shin"].value = IP, IA, N
    vbo = ctx.buffer(np.hstack([v, nrm]).astype("f4").tobytes())
    ibo = ctx.buffer(f.astype("i4").tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f 3f", "pos", "nrm")], ibo)
    fbo = ctx.framebuffer(color_attachments=[ctx.texture((W, H), 4, dtype="f4")],
                          depth_attachment=ctx.depth_renderbuffer((W, H)))
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
    ctx.clear(0.0, 0.0, 0.0, 1.0)
    vao.render()
    rgba = np.frombuffer(fbo.read(components=4, dtype="f4"), dtype=np.float32).reshape(H, W, 4)
    return np.ascontiguousarray(rgba[::-1, :, :3])  # GL's row 0 is the bottom


def test_an_opengl_phong_render_against_the_reference():
    v, nrm, f = uv_sphere()
    scene = refshade.Scene.from_dict({
        "render": {"width": W, "height": H, "model": "phong"},
        "camera": {"eye": EYE, "target": TARGET, "up": UP, "fov_y_deg": FOV_Y, "near": NEAR, "far": FAR},
        "ambient": {"intensity": [IA] * 3},
        "light": [{"kind": "point", "position": LIGHT, "intensity": [IP] * 3}],
        "object": [{"vertices": v, "faces": f, "normals": nrm,
                    "material": {"ka": KA, "kd": KD, "ks": KS, "n": N}}],
    })
    ref = refshade.render(scene)
    gl = gl_phong(v, nrm, f)
    c = refshade.compare(gl, ref)
    # inside the silhouette (the reference's object mask, eroded by a pixel)
    hit = ref.aov["object_id"] == 0
    inner = hit.copy()
    inner[1:, :] &= hit[:-1, :]
    inner[:-1, :] &= hit[1:, :]
    inner[:, 1:] &= hit[:, :-1]
    inner[:, :-1] &= hit[:, 1:]
    diff = np.abs(gl - ref.image).max(axis=2)
    assert inner.sum() > 0.3 * W * H
    assert diff[inner].max() < 1e-4, (diff[inner].max(), np.unravel_index(np.argmax(diff * inner), diff.shape))
    # coverage: GL's and the reference's silhouettes differ on at most the 1-pixel rim
    gl_hit = gl.max(axis=2) > 0
    assert (gl_hit != hit).sum() <= (hit & ~inner).sum(), ((gl_hit != hit).sum(), (hit & ~inner).sum())
    # the whole image through refshade.compare: FLIP sees only the rim
    assert c["flip"]["pooled"]["mean"] < 0.01, c["flip"]
    assert c["pixel"]["psnr_db"] > 40, c["pixel"]
