"""PNG frames hold straight (unassociated) alpha and say they are sRGB: what Pillow, a browser
or any compositor reads back is the colour of the covered part of a pixel, not that colour
darkened by its coverage (docs/architecture.md, "Frames")."""
import base64
import io
import json
import struct
import subprocess

import numpy as np
import pytest

PIL = pytest.importorskip("PIL.Image")

import relit
from conftest import server_env


def srgb8(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 encoding to 8 bits, as the display kernel rounds (floor(v * 255 + 0.5))."""
    v = np.clip(linear, 0.0, 1.0)
    s = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1.0 / 2.4) - 0.055)
    return np.floor(s * 255.0 + 0.5)


def write_quad_scene(root) -> str:
    """A white-ish quad that fills only the middle of the view, its edges across pixels, so a
    4-spp bake has partly covered pixels along them."""
    pos = [(-0.63, -0.41, 0), (0.57, -0.41, 0), (0.57, 0.37, 0), (-0.63, 0.37, 0)]
    nrm = [(0, 0, 1)] * 4
    idx = [0, 1, 2, 0, 2, 3]
    blob = b"".join(struct.pack("<3f", *p) for p in pos) + b"".join(struct.pack("<3f", *n) for n in nrm)
    blob += struct.pack("<6H", *idx)
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"name": "quad", "mesh": 0}, {"camera": 0, "translation": [0, 0, 2.5]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1}}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.3, 1], "metallicFactor": 0}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0}]}],
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 48},
                        {"buffer": 0, "byteOffset": 96, "byteLength": 12}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                       "min": [-0.63, -0.41, 0], "max": [0.57, 0.37, 0]},
                      {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                      {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    }
    (root / "quad.gltf").write_text(json.dumps(doc))
    return "quad.gltf"


def test_a_half_covered_pixel_decodes_in_pillow_to_its_straight_colour(relit_bin, server, tmp_path):
    root = server.root
    scene = write_quad_scene(root)
    o = subprocess.run([str(relit_bin), "bake", "--quiet", "--scene", str(root / scene), "--res", "48x32", "--spp", "4",
                        "--ao-samples", "0", "--out", str(root / "quad.exr")], env=server_env(), capture_output=True, text=True)
    assert o.returncode == 0, o.stderr
    rig = {"relit_rig": 1, "lights": [{"name": "front", "type": "omni", "position": [0.3, 0.4, 2], "intensity": 3}]}
    with relit.connect(server.address, client="pytest-png") as c, c.open("quad.exr", no_shadows=True) as s:
        s.set_rig(rig)
        hdr = s.frame("rgba16f").array.astype(np.float64)  # linear, premultiplied by coverage
        png = s.frame("png")
    img = PIL.open(io.BytesIO(png.data))
    assert img.mode == "RGBA"
    # The sRGB chunk (and its gAMA fallback) tell viewers how to show the values.
    assert "srgb" in img.info and abs(img.info["gamma"] - 0.45455) < 1e-5, img.info
    got = np.asarray(img).astype(np.float64)
    a = hdr[..., 3]
    partial = (a > 0.2) & (a < 0.8)
    assert partial.sum() >= 10, "the quad's edges cross pixels"
    # Straight colour: the premultiplied radiance over the coverage, then sRGB. 1/255 covers the
    # 8-bit rounding of the two sides and the half floats of the reference (2^-11 relative).
    want = srgb8(hdr[..., :3] / np.maximum(a, 1e-6)[..., None])
    diff = np.abs(got[..., :3] - want)[partial]
    assert diff.max() <= 1.0, f"straight colour off by {diff.max()} codes"
    assert np.all(np.abs(got[..., 3] - np.floor(a * 255 + 0.5)) <= 1.0)
    # Premultiplied values would be darker by the coverage: far more than 1/255 at these pixels.
    premultiplied = srgb8(hdr[..., :3])[partial]
    assert np.abs(got[..., :3][partial] - premultiplied).max() > 20
