// The built-in demo scene: a small set (a tiled floor and two plastered walls forming a corner)
// with a few objects on it, each wearing a layered procedural material. It exists so that
// everything downstream (baker, lights, server, golden images) can run without any file.
//
// The curved objects are tessellated far beyond what they need (over a million triangles in
// all): relighting cost must not depend on scene complexity, and the demo shows it.
//
// Layout (world space: right-handed, y up, metres; the floor is y = 0):
//   back wall   z = -3, facing +z;  side wall  x = -4.2, facing +x (the corner is at the left)
//   painted sphere (rust over paint)        left, in front of the corner
//   wooden block (dirt over wood) with a copper torus (verdigris over copper) standing on it
//   stone blob (moss over stone)            centre right
//   plastic can (label over plastic, metal lid, clear coat)   front right
//   light panel (emissive diffuser in a dark housing) on the back wall
//
// Every pattern below is a pure function of the shading point and of constants captured by
// value, so the baker may call them from any number of threads.
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <glm/glm.hpp>

#include "noise.hpp"
#include "relit/error.hpp"
#include "relit/scene.hpp"

namespace relit {

namespace {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kTwoPi = 2.0f * kPi;

// --- geometry --------------------------------------------------------------------------------

struct Vertex {
    glm::vec3 p;
    glm::vec3 n;
    glm::vec2 uv;
};

// Runs body(i) for i in [0, n) on up to hardware_concurrency threads (rows of a patch).
template <typename F>
void parallel_rows(int n, const F& body) {
    const int threads = std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, 8);
    if (threads == 1 || n < 64) {
        for (int i = 0; i < n; ++i) body(i);
        return;
    }
    std::vector<std::thread> pool;
    pool.reserve(threads - 1);
    auto run = [&](int t) {
        for (int i = t; i < n; i += threads) body(i);
    };
    for (int t = 1; t < threads; ++t) pool.emplace_back(run, t);
    run(0);
    for (std::thread& th : pool) th.join();
}

// Appends a (nu x nv)-quad grid patch to `mesh`. vert(i, j), i in [0, nu], j in [0, nv], gives
// the vertex at grid point (i, j) (its normal need not be normalised). The winding is chosen so
// that front faces are counter-clockwise seen from the side the normals point to. A triangle
// with two coincident corners (the rows that collapse at a pole) is left out.
template <typename F>
void add_patch(Mesh& mesh, int nu, int nv, const F& vert) {
    const size_t base = mesh.positions.size();
    const size_t count = static_cast<size_t>(nu + 1) * static_cast<size_t>(nv + 1);
    mesh.positions.resize(base + count);
    mesh.normals.resize(base + count);
    mesh.uvs.resize(base + count);
    auto at = [&](int i, int j) { return base + static_cast<size_t>(j) * (nu + 1) + i; };
    parallel_rows(nv + 1, [&](int j) {
        for (int i = 0; i <= nu; ++i) {
            const Vertex v = vert(i, j);
            const size_t k = at(i, j);
            mesh.positions[k] = v.p;
            const float len = glm::length(v.n);
            mesh.normals[k] = len > 0.0f ? v.n / len : glm::vec3(0.0f, 1.0f, 0.0f);
            mesh.uvs[k] = v.uv;
        }
    });

    // Decide the winding from a few quads along the diagonal: the parametrisation's orientation
    // is the same everywhere on a patch.
    float orientation = 0.0f;
    for (int s = 1; s <= 7; ++s) {
        const int i = std::min(nu - 1, nu * s / 8), j = std::min(nv - 1, nv * s / 8);
        const glm::vec3 a = mesh.positions[at(i, j)], b = mesh.positions[at(i + 1, j)],
                        c = mesh.positions[at(i + 1, j + 1)];
        const glm::vec3 n = mesh.normals[at(i, j)] + mesh.normals[at(i + 1, j)] + mesh.normals[at(i + 1, j + 1)];
        orientation += glm::dot(glm::cross(b - a, c - a), n);
    }
    const bool flip = orientation < 0.0f;

    // Count the kept triangles per row first so that rows can be written in parallel.
    auto keep = [&](size_t a, size_t b, size_t c) {
        const glm::vec3 &pa = mesh.positions[a], &pb = mesh.positions[b], &pc = mesh.positions[c];
        return pa != pb && pb != pc && pa != pc;
    };
    std::vector<size_t> row_start(nv + 1, 0);
    for (int j = 0; j < nv; ++j) {
        size_t n = 0;
        for (int i = 0; i < nu; ++i) {
            n += keep(at(i, j), at(i + 1, j), at(i + 1, j + 1));
            n += keep(at(i, j), at(i + 1, j + 1), at(i, j + 1));
        }
        row_start[j + 1] = row_start[j] + n;
    }
    const size_t ibase = mesh.indices.size();
    mesh.indices.resize(ibase + 3 * row_start[nv]);
    parallel_rows(nv, [&](int j) {
        uint32_t* out = mesh.indices.data() + ibase + 3 * row_start[j];
        auto emit = [&](size_t a, size_t b, size_t c) {
            if (!keep(a, b, c)) return;
            if (flip) std::swap(b, c);
            *out++ = static_cast<uint32_t>(a);
            *out++ = static_cast<uint32_t>(b);
            *out++ = static_cast<uint32_t>(c);
        };
        for (int i = 0; i < nu; ++i) {
            const size_t a = at(i, j), b = at(i + 1, j), c = at(i + 1, j + 1), d = at(i, j + 1);
            emit(a, b, c);
            emit(a, c, d);
        }
    });
}

// A rotation about the y axis.
glm::mat3 rotate_y(float angle) {
    const float c = std::cos(angle), s = std::sin(angle);
    // Columns: images of x, y, z.
    return glm::mat3(glm::vec3(c, 0.0f, -s), glm::vec3(0.0f, 1.0f, 0.0f), glm::vec3(s, 0.0f, c));
}

glm::mat3 rotate_x(float angle) {
    const float c = std::cos(angle), s = std::sin(angle);
    return glm::mat3(glm::vec3(1.0f, 0.0f, 0.0f), glm::vec3(0.0f, c, s), glm::vec3(0.0f, -s, c));
}

// A rectangle origin + s * edge_u + t * edge_v, (s, t) in [0,1]^2, normal edge_u x edge_v,
// uv = (s, t) * uv_scale.
Mesh make_quad(const std::string& name, glm::vec3 origin, glm::vec3 edge_u, glm::vec3 edge_v, int nu, int nv,
               glm::vec2 uv_scale) {
    Mesh m;
    m.name = name;
    const glm::vec3 n = glm::normalize(glm::cross(edge_u, edge_v));
    add_patch(m, nu, nv, [&](int i, int j) {
        const float s = static_cast<float>(i) / nu, t = static_cast<float>(j) / nv;
        return Vertex{origin + s * edge_u + t * edge_v, n, glm::vec2(s, t) * uv_scale};
    });
    return m;
}

// The unit direction at polar angle theta = pi t (from +y) and azimuth phi = 2 pi s (from +x
// towards +z). The poles are exact (sin = 0) so their vertices coincide.
glm::vec3 sphere_direction(int i, int nu, int j, int nv) {
    const float phi = kTwoPi * static_cast<float>(i) / nu;
    const float theta = kPi * static_cast<float>(j) / nv;
    const float st = (j == 0 || j == nv) ? 0.0f : std::sin(theta);
    const float ct = j == 0 ? 1.0f : (j == nv ? -1.0f : std::cos(theta));
    const float cp = i == nu ? 1.0f : std::cos(phi), sp = i == nu ? 0.0f : std::sin(phi);
    return glm::vec3(st * cp, ct, st * sp);
}

Mesh make_sphere(const std::string& name, glm::vec3 centre, float radius, int nu, int nv) {
    Mesh m;
    m.name = name;
    add_patch(m, nu, nv, [&](int i, int j) {
        const glm::vec3 d = sphere_direction(i, nu, j, nv);
        return Vertex{centre + radius * d, d, glm::vec2(static_cast<float>(i) / nu, 1.0f - static_cast<float>(j) / nv)};
    });
    return m;
}

// A sphere displaced along its radius: r(d) = radius * (1 + amplitude * fbm(frequency * d)).
// The normals are exact: for F(x) = |x| - rho(x/|x|) the gradient at radius rho is
// d - (I - d d^T) grad(rho) / rho.
Mesh make_blob(const std::string& name, glm::vec3 centre, float radius, float amplitude, float frequency, int nu,
               int nv) {
    Mesh m;
    m.name = name;
    const glm::vec3 seed_offset(3.7f, -1.3f, 8.1f);  // picks a pleasant lump for the demo
    add_patch(m, nu, nv, [&](int i, int j) {
        const glm::vec3 d = sphere_direction(i, nu, j, nv);
        const NoiseGrad h = fbm_grad(frequency * d + seed_offset, 4);
        const float rho = radius * (1.0f + amplitude * h.value);
        const glm::vec3 grad_rho = radius * amplitude * frequency * h.grad;
        const glm::vec3 tangential = grad_rho - glm::dot(grad_rho, d) * d;
        const glm::vec3 n = d - tangential / rho;
        return Vertex{centre + rho * d, n, glm::vec2(static_cast<float>(i) / nu, 1.0f - static_cast<float>(j) / nv)};
    });
    return m;
}

// A torus around its local y axis (major radius R, tube radius r), then rotated and moved.
Mesh make_torus(const std::string& name, glm::vec3 centre, const glm::mat3& rotation, float R, float r, int nu,
                int nv) {
    Mesh m;
    m.name = name;
    add_patch(m, nu, nv, [&](int i, int j) {
        const float u = kTwoPi * static_cast<float>(i) / nu, v = kTwoPi * static_cast<float>(j) / nv;
        const float cu = i == nu ? 1.0f : std::cos(u), su = i == nu ? 0.0f : std::sin(u);
        const float cv = j == nv ? 1.0f : std::cos(v), sv = j == nv ? 0.0f : std::sin(v);
        const glm::vec3 n(cv * cu, sv, cv * su);
        const glm::vec3 p((R + r * cv) * cu, r * sv, (R + r * cv) * su);
        return Vertex{centre + rotation * p, rotation * n,
                      glm::vec2(static_cast<float>(i) / nu, static_cast<float>(j) / nv)};
    });
    return m;
}

// One point of a lathe profile: radius, height, outward normal in the (radius, height) plane.
struct ProfilePoint {
    float rho, y, n_rho, n_y;
};

// A surface of revolution around the vertical axis through `base`; u = azimuth / 2 pi,
// v = arc length along the profile / total length. phi0 rotates the seam.
Mesh make_lathe(const std::string& name, glm::vec3 base, const std::vector<ProfilePoint>& profile, int nu,
                float phi0) {
    Mesh m;
    m.name = name;
    std::vector<float> v(profile.size(), 0.0f);
    for (size_t k = 1; k < profile.size(); ++k)
        v[k] = v[k - 1] + std::hypot(profile[k].rho - profile[k - 1].rho, profile[k].y - profile[k - 1].y);
    for (float& x : v) x /= v.back();
    const int nv = static_cast<int>(profile.size()) - 1;
    add_patch(m, nu, nv, [&](int i, int j) {
        const float phi = phi0 + kTwoPi * static_cast<float>(i) / nu;
        const float c = std::cos(phi), s = std::sin(phi);
        const ProfilePoint& q = profile[j];
        // rho is exactly 0 on the axis, so the rows there collapse to one point (+-0 compare equal).
        return Vertex{base + glm::vec3(q.rho * c, q.y, q.rho * s), glm::vec3(q.n_rho * c, q.n_y, q.n_rho * s),
                      glm::vec2(static_cast<float>(i) / nu, v[j])};
    });
    return m;
}

// A can: flat bottom, a fillet of radius f into the side, the side, a fillet into the flat top.
std::vector<ProfilePoint> can_profile(float r, float h, float f, int n_disk, int n_fillet, int n_side) {
    std::vector<ProfilePoint> p;
    for (int k = 0; k < n_disk; ++k) p.push_back({(r - f) * k / n_disk, 0.0f, 0.0f, -1.0f});
    for (int k = 0; k < n_fillet; ++k) {
        const float a = -0.5f * kPi + 0.5f * kPi * k / n_fillet;
        p.push_back({r - f + f * std::cos(a), f + f * std::sin(a), std::cos(a), std::sin(a)});
    }
    for (int k = 0; k < n_side; ++k) p.push_back({r, f + (h - 2.0f * f) * k / n_side, 1.0f, 0.0f});
    for (int k = 0; k < n_fillet; ++k) {
        const float a = 0.5f * kPi * k / n_fillet;
        p.push_back({r - f + f * std::cos(a), h - f + f * std::sin(a), std::cos(a), std::sin(a)});
    }
    for (int k = 0; k <= n_disk; ++k) p.push_back({(r - f) * (n_disk - k) / n_disk, h, 0.0f, 1.0f});
    return p;
}

// The v (normalised arc length) of height y on the side of can_profile(r, h, f, ...).
float can_side_v(float r, float h, float f, float y) {
    const float disk = r - f, fillet = 0.5f * kPi * f, side = h - 2.0f * f;
    const float total = 2.0f * disk + 2.0f * fillet + side;
    return (disk + fillet + std::clamp(y - f, 0.0f, side)) / total;
}

// A box with rounded edges and corners: half extents `half`, edge radius `radius`, rotated and
// moved. Built from six face grids whose vertices are pushed onto the rounded surface
// (p = clamp(q, -inner, inner) + radius * normalize(q - clamp(q))); the grid lines are spaced so
// that the rounded bands get `n_round` segments of equal angle. Each face has uv in [0,1]^2.
Mesh make_rounded_box(const std::string& name, glm::vec3 centre, const glm::mat3& rotation, glm::vec3 half,
                      float radius, int n_flat, int n_round) {
    Mesh m;
    m.name = name;
    const glm::vec3 inner = half - glm::vec3(radius);
    // Grid coordinates along each axis, from -half to +half.
    auto axis_coords = [&](float h, float in) {
        std::vector<float> c;
        for (int k = 0; k < n_round; ++k) {
            const float a = 0.25f * kPi * (n_round - k) / n_round;
            c.push_back(-in - radius * std::tan(a));
        }
        for (int k = 0; k <= n_flat; ++k) c.push_back(-in + 2.0f * in * k / n_flat);
        for (int k = n_round - 1; k >= 0; --k) c.push_back(-c[k]);
        c.front() = -h;
        c.back() = h;
        return c;
    };
    const std::array<std::vector<float>, 3> coords = {axis_coords(half.x, inner.x), axis_coords(half.y, inner.y),
                                                      axis_coords(half.z, inner.z)};
    for (int axis = 0; axis < 3; ++axis) {
        for (int sign = -1; sign <= 1; sign += 2) {
            const int a = (axis + 1) % 3, b = (axis + 2) % 3;
            const std::vector<float>&ca = coords[a], &cb = coords[b];
            const int nu = static_cast<int>(ca.size()) - 1, nv = static_cast<int>(cb.size()) - 1;
            add_patch(m, nu, nv, [&](int i, int j) {
                glm::vec3 q;
                q[axis] = sign * half[axis];
                q[a] = ca[i];
                q[b] = cb[j];
                const glm::vec3 core = glm::clamp(q, -inner, inner);
                const glm::vec3 n = glm::normalize(q - core);
                const glm::vec3 p = core + radius * n;
                const glm::vec2 uv((ca[i] + half[a]) / (2.0f * half[a]), (cb[j] + half[b]) / (2.0f * half[b]));
                return Vertex{centre + rotation * p, rotation * n, uv};
            });
        }
    }
    return m;
}

// --- pattern helpers -------------------------------------------------------------------------

float smoothstep(float e0, float e1, float x) {
    const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
    return t * t * (3.0f - 2.0f * t);
}

// 1 inside [lo, hi], 0 outside, with soft edges of width w.
float band(float x, float lo, float hi, float w) { return smoothstep(lo - w, lo, x) * (1.0f - smoothstep(hi, hi + w, x)); }

SurfaceParams params(glm::vec3 Kd, glm::vec3 Ks, float rough, glm::vec3 Kr = glm::vec3(0.0f),
                     glm::vec3 Ke = glm::vec3(0.0f)) {
    SurfaceParams p;
    p.Kd = Kd;
    p.Ks = Ks;
    p.rough = rough;
    p.Kr = Kr;
    p.Ke = Ke;
    return p;
}

Layer layer(std::string name, LayerBlend blend, std::function<SurfaceParams(const ShadingPoint&)> p,
            std::function<float(const ShadingPoint&)> mask = {}) {
    return Layer{std::move(name), blend, std::move(p), std::move(mask)};
}

// --- materials -------------------------------------------------------------------------------

// Floor: square tiles of two tones (a muted checkerboard, each tile slightly different) with
// grout lines laid over them.
Material tiled_floor() {
    constexpr float kTile = 0.6f;      // metres
    constexpr float kGrout = 0.006f;   // half width of a grout line, metres
    Material m;
    m.name = "tiled_floor";
    m.layers.push_back(layer("tiles", LayerBlend::Over, [](const ShadingPoint& sp) {
        const float x = sp.P.x / kTile, z = sp.P.z / kTile;
        const int ix = static_cast<int>(std::floor(x)), iz = static_cast<int>(std::floor(z));
        const bool dark = ((ix + iz) & 1) != 0;
        const float vary = cell_random(ix, 0, iz, 11u) - 0.5f;             // per-tile tone
        const float mottle = fbm(glm::vec3(sp.P.x, 0.0f, sp.P.z) * 3.0f, 4);  // within a tile
        const glm::vec3 light(0.52f, 0.49f, 0.43f), darker(0.33f, 0.30f, 0.27f);
        const glm::vec3 base = dark ? darker : light;
        const glm::vec3 Kd = glm::clamp(base * (1.0f + 0.12f * vary + 0.18f * mottle), 0.0f, 0.85f);
        return params(Kd, glm::vec3(0.06f), 0.28f, glm::vec3(0.03f));
    }));
    m.layers.push_back(layer(
        "grout", LayerBlend::Over,
        [](const ShadingPoint& sp) {
            const float g = 0.25f + 0.04f * fbm(sp.P * 20.0f, 2);
            return params(glm::vec3(g, g * 0.96f, g * 0.9f), glm::vec3(0.01f), 1.0f);
        },
        [](const ShadingPoint& sp) {
            const float fx = sp.P.x / kTile - std::floor(sp.P.x / kTile);
            const float fz = sp.P.z / kTile - std::floor(sp.P.z / kTile);
            const float d = kTile * std::min(std::min(fx, 1.0f - fx), std::min(fz, 1.0f - fz));
            return 1.0f - smoothstep(kGrout * 0.6f, kGrout * 1.4f, d);
        }));
    return m;
}

// Walls: warm off-white plaster with a low-contrast cloudy variation, and a satin-painted dado
// (wainscot) below a rail height.
Material plaster_walls() {
    Material m;
    m.name = "plaster_walls";
    m.layers.push_back(layer("plaster", LayerBlend::Over, [](const ShadingPoint& sp) {
        const float cloud = fbm(sp.P * 1.3f, 4);
        const float grain = fbm(sp.P * 23.0f, 2);
        const glm::vec3 Kd = glm::vec3(0.62f, 0.58f, 0.52f) * (1.0f + 0.10f * cloud + 0.04f * grain);
        return params(Kd, glm::vec3(0.02f), 0.9f);
    }));
    m.layers.push_back(layer(
        "dado_paint", LayerBlend::Over,
        [](const ShadingPoint& sp) {
            const float streak = fbm(glm::vec3(sp.P.x * 6.0f, sp.P.y * 0.8f, sp.P.z * 6.0f), 3);
            const glm::vec3 Kd = glm::vec3(0.22f, 0.26f, 0.22f) * (1.0f + 0.05f * streak);
            return params(Kd, glm::vec3(0.07f), 0.35f, glm::vec3(0.02f));
        },
        [](const ShadingPoint& sp) { return 1.0f - smoothstep(0.895f, 0.905f, sp.P.y); }));
    return m;
}

// Painted steel sphere: glossy petrol-blue paint with a specular sheen, rusted through in blooms
// (an fbm threshold), more towards the bottom where water would sit. Rust is rough, diffuse and
// varies from dark brown to orange.
Material rusty_paint(glm::vec3 centre, float radius) {
    Material m;
    m.name = "rusty_paint";
    m.layers.push_back(layer("paint", LayerBlend::Over, [](const ShadingPoint& sp) {
        const float v = fbm(sp.P * 4.0f, 3);
        const glm::vec3 Kd = glm::vec3(0.05f, 0.19f, 0.27f) * (1.0f + 0.08f * v);
        return params(Kd, glm::vec3(0.28f), 0.22f, glm::vec3(0.08f));
    }));
    m.layers.push_back(layer(
        "rust", LayerBlend::Over,
        [](const ShadingPoint& sp) {
            const float t = fbm(sp.P * 7.0f, 4);
            const float pits = turbulence(sp.P * 31.0f, 2);
            const glm::vec3 dark(0.15f, 0.055f, 0.025f), orange(0.46f, 0.19f, 0.06f);
            const glm::vec3 Kd = glm::mix(dark, orange, smoothstep(-0.35f, 0.35f, t)) * (0.8f + 0.4f * pits);
            return params(Kd, glm::vec3(0.02f), 0.92f);
        },
        [centre, radius](const ShadingPoint& sp) {
            const glm::vec3 q = (sp.P - centre) / radius;
            const float n = fbm(q * 2.4f + glm::vec3(5.0f, 1.0f, -2.0f), 5);
            return smoothstep(0.03f, 0.11f, n - 0.16f * q.y);
        }));
    return m;
}

// A block cut from a log: ring stripes around an axis off the block (so the faces show arcs and
// stripes), warped by noise, with fine grain; dirt accumulates near the floor (height + noise).
Material dirty_wood(glm::vec3 centre, glm::mat3 rotation) {
    Material m;
    m.name = "dirty_wood";
    const glm::mat3 to_local = glm::transpose(rotation);
    m.layers.push_back(layer("wood", LayerBlend::Over, [centre, to_local](const ShadingPoint& sp) {
        const glm::vec3 q = to_local * (sp.P - centre);
        // The log's axis runs along local x through (y, z) = (-0.9, -1.2).
        const glm::vec2 d(q.y + 0.9f, q.z + 1.2f);
        const float warp = 0.035f * fbm(glm::vec3(q.x * 1.5f, q.y * 3.0f, q.z * 3.0f), 3);
        const float rings = (glm::length(d) + warp) * 11.0f;
        const float f = rings - std::floor(rings);
        // Late wood: a narrow dark band at the end of each ring.
        const float late = smoothstep(0.55f, 0.8f, f) * (1.0f - smoothstep(0.9f, 1.0f, f));
        const float grain = fbm(glm::vec3(q.x * 3.0f, q.y * 60.0f, q.z * 60.0f), 2);
        const glm::vec3 early(0.55f, 0.36f, 0.19f), dark(0.29f, 0.15f, 0.07f);
        const glm::vec3 Kd = glm::mix(early, dark, late) * (1.0f + 0.12f * grain);
        return params(Kd, glm::vec3(0.06f), 0.45f, glm::vec3(0.01f));
    }));
    m.layers.push_back(layer(
        "dirt", LayerBlend::Over,
        [](const ShadingPoint& sp) {
            const float v = fbm(sp.P * 9.0f, 3);
            const glm::vec3 Kd = glm::vec3(0.14f, 0.115f, 0.085f) * (1.0f + 0.3f * v);
            return params(Kd, glm::vec3(0.01f), 1.0f);
        },
        [](const ShadingPoint& sp) {
            const float h = sp.P.y + 0.14f * fbm(sp.P * 5.0f + glm::vec3(2.0f, 0.0f, 7.0f), 4);
            return 1.0f - smoothstep(0.06f, 0.32f, h);
        }));
    return m;
}

// Copper with a verdigris patina in patches, favouring upward-facing surfaces.
Material patinated_copper() {
    Material m;
    m.name = "patinated_copper";
    m.layers.push_back(layer("copper", LayerBlend::Over, [](const ShadingPoint& sp) {
        const float v = fbm(sp.P * 12.0f, 2);
        return params(glm::vec3(0.07f, 0.03f, 0.015f), glm::vec3(0.62f, 0.36f, 0.22f) * (1.0f + 0.05f * v),
                      0.25f, glm::vec3(0.2f, 0.12f, 0.07f));
    }));
    m.layers.push_back(layer(
        "verdigris", LayerBlend::Over,
        [](const ShadingPoint& sp) {
            const float t = fbm(sp.P * 18.0f, 3);
            const glm::vec3 Kd = glm::mix(glm::vec3(0.18f, 0.42f, 0.36f), glm::vec3(0.36f, 0.62f, 0.52f),
                                          smoothstep(-0.3f, 0.3f, t));
            return params(Kd, glm::vec3(0.02f), 0.85f);
        },
        [](const ShadingPoint& sp) {
            const float n = fbm(sp.P * 5.0f + glm::vec3(-4.0f, 2.0f, 9.0f), 5);
            return smoothstep(0.0f, 0.1f, n + 0.22f * sp.N.y - 0.06f);
        }));
    return m;
}

// Weathered stone, mottled grey; moss grows on the upward-facing parts.
Material mossy_stone() {
    Material m;
    m.name = "mossy_stone";
    m.layers.push_back(layer("stone", LayerBlend::Over, [](const ShadingPoint& sp) {
        const float t = turbulence(sp.P * 3.0f, 5);
        const float speck = fbm(sp.P * 40.0f, 2);
        const glm::vec3 Kd = glm::vec3(0.40f, 0.38f, 0.35f) * (0.7f + 0.6f * t + 0.1f * speck);
        return params(glm::clamp(Kd, 0.0f, 0.9f), glm::vec3(0.04f), 0.75f);
    }));
    m.layers.push_back(layer(
        "moss", LayerBlend::Over,
        [](const ShadingPoint& sp) {
            const float t = fbm(sp.P * 14.0f, 3);
            const glm::vec3 Kd = glm::mix(glm::vec3(0.07f, 0.16f, 0.03f), glm::vec3(0.20f, 0.31f, 0.06f),
                                          smoothstep(-0.3f, 0.3f, t));
            return params(Kd, glm::vec3(0.01f), 1.0f);
        },
        [](const ShadingPoint& sp) {
            const float n = fbm(sp.P * 4.0f + glm::vec3(1.0f, 7.0f, 3.0f), 4);
            return smoothstep(0.3f, 0.55f, sp.N.y + 0.8f * n);
        }));
    return m;
}

// Glossy red plastic, a printed paper label (a rectangle in uv facing the main camera), a
// brushed-metal lid and a thin clear coat over all of it.
struct LabelFrame {
    float u_centre, u_half;  // azimuthal centre and half width, in u
    float v0, v1;            // v range on the side
    float width, height;     // metres (for an undistorted print)
};

Material labelled_plastic(LabelFrame lf, float v_lid) {
    Material m;
    m.name = "labelled_plastic";
    m.layers.push_back(layer("plastic", LayerBlend::Over, [](const ShadingPoint& sp) {
        return params(glm::vec3(0.55f, 0.055f, 0.045f), glm::vec3(0.04f), 0.32f, glm::vec3(0.02f));
    }));
    // Label coordinates (a, b) in [0,1]^2 at a uv.
    auto label_ab = [lf](const glm::vec2& uv) {
        float du = uv.x - lf.u_centre;
        du -= std::floor(du + 0.5f);  // wrap to [-0.5, 0.5)
        return glm::vec2(0.5f + du / (2.0f * lf.u_half), (uv.y - lf.v0) / (lf.v1 - lf.v0));
    };
    m.layers.push_back(layer(
        "label", LayerBlend::Over,
        [lf, label_ab](const ShadingPoint& sp) {
            const glm::vec2 ab = label_ab(sp.uv);
            const glm::vec2 xy(ab.x * lf.width, ab.y * lf.height);  // metres on the label
            const glm::vec3 paper(0.78f, 0.74f, 0.63f), navy(0.05f, 0.08f, 0.22f), orange(0.80f, 0.36f, 0.06f);
            glm::vec3 c = paper;
            // Navy bands at top and bottom with a thin gold pinstripe.
            if (ab.y < 0.16f || ab.y > 0.84f) c = navy;
            if (std::fabs(ab.y - 0.19f) < 0.008f || std::fabs(ab.y - 0.81f) < 0.008f) c = glm::vec3(0.62f, 0.48f, 0.16f);
            // A round logo: orange disc in a navy ring.
            const float r = glm::length(xy - glm::vec2(0.5f * lf.width, 0.6f * lf.height));
            const float R = 0.17f * lf.height;
            if (r < R) c = orange;
            if (std::fabs(r - R) < 0.012f * lf.height) c = navy;
            // Lines of "text" below the logo: runs of random-length words.
            const float line_h = 0.05f;
            const float ty = (ab.y - 0.22f) / line_h;
            if (ty >= 0.0f && ty < 2.0f && ty - std::floor(ty) < 0.55f && ab.x > 0.15f && ab.x < 0.85f) {
                const int line = static_cast<int>(ty);
                const float wx = ab.x * 22.0f;
                const int word = static_cast<int>(wx);
                const float fx = wx - static_cast<float>(word);
                if (cell_random(word, line, 0, 5u) > 0.18f && fx < 0.55f + 0.4f * cell_random(word, line, 1, 5u))
                    c = glm::vec3(0.12f, 0.1f, 0.1f);
            }
            return params(c, glm::vec3(0.02f), 0.65f);
        },
        [lf, label_ab](const ShadingPoint& sp) {
            const glm::vec2 ab = label_ab(sp.uv);
            const float edge = 0.004f;
            return band(ab.x, 0.0f, 1.0f, edge) * band(ab.y, 0.0f, 1.0f, edge);
        }));
    m.layers.push_back(layer(
        "lid", LayerBlend::Over,
        [](const ShadingPoint& sp) {
            // Brushed aluminium: concentric brushing streaks.
            const float r = std::sqrt(sp.P.x * sp.P.x + sp.P.z * sp.P.z);
            const float brush = fbm(glm::vec3(r * 300.0f, 0.0f, 0.0f), 2);
            return params(glm::vec3(0.08f), glm::vec3(0.55f + 0.05f * brush), 0.3f, glm::vec3(0.2f));
        },
        [v_lid](const ShadingPoint& sp) { return smoothstep(v_lid - 0.004f, v_lid + 0.004f, sp.uv.y); }));
    m.layers.push_back(layer("clear_coat", LayerBlend::Add, [](const ShadingPoint&) {
        return params(glm::vec3(0.0f), glm::vec3(0.04f), 0.06f);
    }));
    return m;
}

// A wall-mounted light panel: a dark anodised housing with a warm emissive diffuser in the
// middle of its front face.
Material light_panel() {
    Material m;
    m.name = "light_panel";
    m.layers.push_back(layer("housing", LayerBlend::Over, [](const ShadingPoint&) {
        return params(glm::vec3(0.04f), glm::vec3(0.2f), 0.35f, glm::vec3(0.04f));
    }));
    m.layers.push_back(layer(
        "diffuser", LayerBlend::Add,
        [](const ShadingPoint&) {
            return params(glm::vec3(0.55f), glm::vec3(0.0f), 1.0f, glm::vec3(0.0f), glm::vec3(3.0f, 2.6f, 2.0f));
        },
        [](const ShadingPoint& sp) {
            if (sp.N.z < 0.9f) return 0.0f;  // the front face only
            return band(sp.uv.x, 0.05f, 0.95f, 0.01f) * band(sp.uv.y, 0.12f, 0.88f, 0.02f);
        }));
    return m;
}

// --- cameras ---------------------------------------------------------------------------------

Camera look_at(const std::string& name, glm::vec3 eye, glm::vec3 target, float yfov) {
    const glm::vec3 forward = glm::normalize(target - eye);
    const glm::vec3 right = glm::normalize(glm::cross(forward, glm::vec3(0.0f, 1.0f, 0.0f)));
    const glm::vec3 up = glm::cross(right, forward);
    Camera c;
    c.name = name;
    c.camera_to_world = glm::mat4(glm::vec4(right, 0.0f), glm::vec4(up, 0.0f), glm::vec4(-forward, 0.0f),
                                  glm::vec4(eye, 1.0f));
    c.yfov = yfov;
    c.znear = 0.01f;
    return c;
}

}  // namespace

Scene make_demo_scene() {
    Scene scene;
    scene.source = "demo";

    // Placement of the objects (shared by geometry, materials and cameras).
    const glm::vec3 sphere_c(-2.25f, 0.85f, -1.25f);
    const float sphere_r = 0.85f;
    const glm::vec3 block_c(-0.45f, 0.45f, -1.95f);
    const glm::vec3 block_half(0.45f, 0.45f, 0.45f);
    const glm::mat3 block_rot = rotate_y(0.42f);
    const float torus_R = 0.40f, torus_r = 0.13f;
    const glm::vec3 torus_c(block_c.x, 2.0f * block_half.y + torus_R + torus_r, block_c.z);
    const glm::mat3 torus_rot = rotate_y(-0.5f) * rotate_x(0.5f * kPi);  // standing on its rim
    const glm::vec3 blob_c(1.3f, 0.48f, -1.35f);
    const float blob_r = 0.55f;
    const glm::vec3 can_base(2.15f, 0.0f, -0.4f);
    const float can_r = 0.3f, can_h = 0.82f, can_f = 0.03f;
    const glm::vec3 main_eye(0.85f, 1.35f, 5.0f), main_target(-0.2f, 0.82f, -1.3f);
    const glm::vec3 close_eye(-1.3f, 1.45f, 2.3f), close_target(-1.97f, 0.92f, -1.6f);

    // Materials (indices used by the meshes below).
    enum : uint32_t { kFloor, kWalls, kRust, kWood, kCopper, kStone, kPlastic, kPanel };
    scene.materials.push_back(tiled_floor());
    scene.materials.push_back(plaster_walls());
    scene.materials.push_back(rusty_paint(sphere_c, sphere_r));
    scene.materials.push_back(dirty_wood(block_c, block_rot));
    scene.materials.push_back(patinated_copper());
    scene.materials.push_back(mossy_stone());
    {
        // The label faces the main camera.
        const glm::vec3 to_cam = main_eye - can_base;
        const float phi_cam = std::atan2(to_cam.z, to_cam.x);  // azimuth from +x towards +z
        LabelFrame lf;
        lf.u_centre = phi_cam / kTwoPi - std::floor(phi_cam / kTwoPi);
        lf.u_half = 0.19f;
        lf.v0 = can_side_v(can_r, can_h, can_f, 0.17f);
        lf.v1 = can_side_v(can_r, can_h, can_f, 0.63f);
        lf.width = 2.0f * lf.u_half * kTwoPi * can_r;
        lf.height = 0.63f - 0.17f;
        const float v_lid = can_side_v(can_r, can_h, can_f, can_h);  // where the top fillet ends
        scene.materials.push_back(labelled_plastic(lf, v_lid - 0.002f));
    }
    scene.materials.push_back(light_panel());

    // Geometry, in object-id order (mesh i is object i + 1).
    std::vector<std::function<Mesh()>> jobs;
    jobs.push_back([] {
        return make_quad("floor", glm::vec3(-7.0f, 0.0f, 7.0f), glm::vec3(14.0f, 0.0f, 0.0f),
                         glm::vec3(0.0f, 0.0f, -10.0f), 56, 40, glm::vec2(14.0f, 10.0f));
    });
    jobs.push_back([] {
        return make_quad("back_wall", glm::vec3(-4.2f, 0.0f, -3.0f), glm::vec3(11.2f, 0.0f, 0.0f),
                         glm::vec3(0.0f, 4.5f, 0.0f), 56, 24, glm::vec2(11.2f, 4.5f));
    });
    jobs.push_back([] {
        return make_quad("side_wall", glm::vec3(-4.2f, 0.0f, 7.0f), glm::vec3(0.0f, 0.0f, -10.0f),
                         glm::vec3(0.0f, 4.5f, 0.0f), 40, 24, glm::vec2(10.0f, 4.5f));
    });
    jobs.push_back([=] { return make_sphere("painted_sphere", sphere_c, sphere_r, 768, 384); });
    jobs.push_back([=] { return make_torus("copper_torus", torus_c, torus_rot, torus_R, torus_r, 640, 256); });
    jobs.push_back([=] { return make_blob("stone_blob", blob_c, blob_r, 0.32f, 1.25f, 512, 256); });
    jobs.push_back([=] { return make_rounded_box("wood_block", block_c, block_rot, block_half, 0.035f, 40, 8); });
    jobs.push_back([=] {
        return make_lathe("plastic_can", can_base, can_profile(can_r, can_h, can_f, 24, 16, 96), 512, 0.0f);
    });
    jobs.push_back([] {
        return make_rounded_box("light_panel", glm::vec3(2.0f, 2.15f, -3.0f + 0.03f), glm::mat3(1.0f),
                                glm::vec3(0.8f, 0.22f, 0.03f), 0.012f, 16, 4);
    });
    const std::array<uint32_t, 9> material_of = {kFloor, kWalls, kWalls, kRust, kCopper, kStone, kWood, kPlastic, kPanel};
    RELIT_CHECK_EQ(jobs.size(), material_of.size());

    // The big meshes parallelise internally (over rows), so the objects are built one after another.
    scene.meshes.reserve(jobs.size());
    for (size_t i = 0; i < jobs.size(); ++i) {
        scene.meshes.push_back(jobs[i]());
        scene.meshes.back().material = material_of[i];
    }

    scene.cameras.push_back(look_at("main", main_eye, main_target, 0.48f));
    scene.cameras.push_back(look_at("closeup", close_eye, close_target, 0.58f));

    scene.validate("demo");
    // The demo is generated, not read: its identity is its geometry (docs/architecture.md, "The cache").
    scene.content_hash = mesh_content_hash(scene.meshes);
    return scene;
}

}  // namespace relit
