"""The fog term fused into one pass per ray: a C++/OpenMP kernel built through torch.

``relight``'s eager fog works on whole chunks of rays at a time: each of the
about 30 operations of the cone interval and the march reads and writes a
temporary of (rays x steps) floats, so the CPU moves about a kilobyte per ray
for about 500 floating-point operations. This kernel does the same maths one
ray at a time in registers: gather the ray (tile, pixel), put it in the beam's
frame, cut the analytic cone interval, march the K jittered steps, scale,
write three floats. Open beams skip the gobo; samples outside the beam skip
the exponential; inside the fully lit core of a soft beam the angle (acos) is
not needed, as the profile is 1 there.

It is built once per machine with ``torch.utils.cpp_extension.load_inline``
(g++ with OpenMP; cached by torch under ``TORCH_EXTENSIONS_DIR``). Where it
cannot be built (no compiler), :func:`fused_fog_problem` says why in one line
and the caller marches with the torch code. The maths is the torch code's
(``fog.cone_interval`` and ``fog.march_fog``, the reference the tests hold
this kernel to); comments below name the line of the torch code each part
follows.
"""

from __future__ import annotations

import os

import torch

try:  # the fog's shadow bias, once kernel/shadow.py has it
    from showrender.kernel.shadow import FOG_BIAS_M, FOG_BIAS_REL
except ImportError:  # pragma: no cover
    FOG_BIAS_M, FOG_BIAS_REL = 0.02, 0.01

# Plain C++ (no torch headers): the maths, on raw float32 arrays.
_KERNEL = r"""
#include <cmath>
#include <cstdint>
#include <algorithm>

namespace {

constexpr float kBig = 1e30f;
constexpr float kMinDistance = 0.01f;   // fog.MIN_DISTANCE
constexpr float kPi = 3.14159265358979323846f;
constexpr int64_t kMaxTile = 1024;      // pixels per tile the kernel holds (relight's TILE^2 = 256)

inline float clampf(float x, float lo, float hi) { return std::min(std::max(x, lo), hi); }

// fog.cone_interval for one ray (branch-free, so a tile's rays share the vector lanes).
inline void cone_interval(float cos_half, float z0, float zd, float c0, float b, float t_max,
                          float& ta, float& tb) {
    const float cos2 = cos_half * cos_half;
    const float qa = zd * zd - cos2;
    const float qb = 2.0f * (z0 * zd - cos2 * b);
    const float qc = z0 * z0 - cos2 * c0;
    const float disc = qb * qb - 4.0f * qa * qc;
    const float root = std::sqrt(std::max(disc, 0.0f));
    const float q = -0.5f * (qb + (qb >= 0 ? root : -root));
    const float t1 = std::fabs(qa) > 1e-12f ? q / (qa == 0 ? 1.0f : qa) : kBig;
    const float t2 = std::fabs(q) > 1e-30f ? qc / (q == 0 ? 1.0f : q) : kBig;
    const bool real = disc >= 0;
    const float lo = real ? std::min(t1, t2) : 0.0f;
    const float hi = real ? std::max(t1, t2) : 0.0f;
    const float c1 = std::min(std::max(lo, 0.0f), t_max);
    const float c2 = std::min(std::max(hi, 0.0f), t_max);
    auto inside = [&](float t) {
        const float z = z0 + t * zd;
        const float r = std::sqrt(std::max(c0 + 2.0f * b * t + t * t, 0.0f));
        return (z >= cos_half * r) && (z > 0);
    };
    const bool m0 = inside(0.5f * c1), m1 = inside(0.5f * (c1 + c2)), m2 = inside(0.5f * (c2 + t_max));
    ta = m0 ? 0.0f : (m1 ? c1 : (m2 ? c2 : 0.0f));
    tb = m2 ? t_max : (m1 ? c2 : (m0 ? c1 : 0.0f));
    if (cos_half <= 0) { ta = 0.0f; tb = t_max; }
}

// What a ray's march needs: the beam, the fog, the gobo and the distance map of its item.
struct Item {
    float fx, fy, fz;        // camera minus fixture, beam frame (right, up, forward)
    float ox, oy, oz;        // the same, world axes (the distance map's)
    float h, ramp, tan_h;    // half-angle, 1 / soft width (1e9: hard), tan(h)
    float hg_a, hg_b, hg_num, sigma_t;
    const float* gobo;       // (Sg, Sg, C) or null for open
    int gsize, channels;
    const float* texels;     // the light's distance map (rows, 2 rows), or null
    int rows;
};

// fog.march_fog for one ray: K jittered steps in [ta, tb], the steps side by side in the
// vector lanes (libmvec's acosf/expf/atan2f); returns the sum times the step, per channel.
template <bool GOBO, bool SHADOW>
inline void march_ray(const Item& it, float ta, float tb, const float* __restrict jk, int steps,
                      float dx, float dy, float dz, float vx, float vy, float vz, float b, float* acc) {
    const float dt = (tb - ta) / static_cast<float>(steps);
    const float px = it.fx - b * dx, py = it.fy - b * dy, pz = it.fz - b * dz;
    const float perp2 = px * px + py * py + pz * pz;  // |w|^2 = (closest approach)^2 + (t + b)^2
    const int gs = it.gsize, stride = it.channels;
    const int m = stride > 1 ? 1 : 0, e = stride > 1 ? 2 : 0;  // grey gobos: channel 0 three times
    const float rows = static_cast<float>(it.rows), map_scale = rows / kPi;
    const int width = 2 * it.rows;
    float a0 = 0.0f, a1 = 0.0f, a2 = 0.0f;
    #pragma omp simd reduction(+:a0, a1, a2)
    for (int k = 0; k < steps; ++k) {
        const float s = ta + (static_cast<float>(k) + jk[k]) * dt;
        const float z = it.fz + s * dz;
        const float r2 = std::max(perp2 + (s + b) * (s + b), kMinDistance * kMinDistance);
        const float r = std::sqrt(r2);
        const float mask = clampf((it.h - std::acos(clampf(z / r, -1.0f, 1.0f))) * it.ramp, 0.0f, 1.0f);
        const float cos_phase = clampf(-(b + s) / r, -1.0f, 1.0f);
        const float denom = it.hg_a - it.hg_b * cos_phase;  // 1 + g^2 - 2 g cos
        float w = mask * it.hg_num * std::exp(-it.sigma_t * (r + s)) / (r2 * denom * std::sqrt(denom));
        if (SHADOW) {  // shadow.shadow_lookup: 2x2 percentage-closer filtering
            const float wx = it.ox + s * vx, wy = it.oy + s * vy, wz = it.oz + s * vz;
            const float x = std::atan2(wy, wx) * map_scale + (rows - 0.5f);
            const float y = std::acos(clampf(wz / r, -1.0f, 1.0f)) * map_scale - 0.5f;
            const float x0 = std::floor(x), y0 = std::floor(y);
            const float ex = x - x0, ey = y - y0;
            int c0 = static_cast<int>(x0) % width;
            c0 = c0 < 0 ? c0 + width : c0;
            const int c1 = c0 + 1 == width ? 0 : c0 + 1;
            const int r0 = std::min(std::max(static_cast<int>(y0), 0), it.rows - 1);
            const int r1 = std::min(std::max(static_cast<int>(y0) + 1, 0), it.rows - 1);
            const float limit = r * (1.0f - FOG_BIAS_REL) - FOG_BIAS_M;
            const float s00 = it.texels[r0 * width + c0] >= limit ? 1.0f : 0.0f;
            const float s01 = it.texels[r0 * width + c1] >= limit ? 1.0f : 0.0f;
            const float s10 = it.texels[r1 * width + c0] >= limit ? 1.0f : 0.0f;
            const float s11 = it.texels[r1 * width + c1] >= limit ? 1.0f : 0.0f;
            const float top = s00 + (s01 - s00) * ex, bottom = s10 + (s11 - s10) * ex;
            w *= top + (bottom - top) * ey;
        }
        if (GOBO) {  // beam.gobo_uv and beam.sample_gobo (bilinear, edges clamped)
            const float zt = std::max(z, 1e-12f) * it.tan_h;
            const float u = clampf(0.5f + 0.5f * (it.fx + s * dx) / zt, 0.0f, 1.0f);
            const float v = clampf(0.5f - 0.5f * (it.fy + s * dy) / zt, 0.0f, 1.0f);
            const float gx = u * gs - 0.5f, gy = v * gs - 0.5f;
            const float x0f = std::floor(gx), y0f = std::floor(gy);
            const float wx = gx - x0f, wy = gy - y0f;
            const int x0 = std::min(std::max(static_cast<int>(x0f), 0), gs - 1);
            const int y0 = std::min(std::max(static_cast<int>(y0f), 0), gs - 1);
            const int x1 = std::min(x0 + 1, gs - 1), y1 = std::min(y0 + 1, gs - 1);
            const int i00 = (y0 * gs + x0) * stride, i01 = (y0 * gs + x1) * stride;
            const int i10 = (y1 * gs + x0) * stride, i11 = (y1 * gs + x1) * stride;
            const float w00 = w * (1 - wx) * (1 - wy), w01 = w * wx * (1 - wy);
            const float w10 = w * (1 - wx) * wy, w11 = w * wx * wy;
            const float* g = it.gobo;
            a0 += w00 * g[i00] + w01 * g[i01] + w10 * g[i10] + w11 * g[i11];
            a1 += w00 * g[i00 + m] + w01 * g[i01 + m] + w10 * g[i10 + m] + w11 * g[i11 + m];
            a2 += w00 * g[i00 + e] + w01 * g[i01 + e] + w10 * g[i10 + e] + w11 * g[i11 + e];
        } else {
            a0 += w;
        }
    }
    acc[0] = a0 * dt;
    acc[1] = (GOBO ? a1 : a0) * dt;
    acc[2] = (GOBO ? a2 : a0) * dt;
}

}  // namespace

// Fog of items (look, light, tile) into o (A, S, 3), already times rgb, candela and sigma_s.
void fog_items_raw(
    int64_t items, int64_t size, int64_t kmax, int64_t gsize, int64_t channels, int64_t lights, int64_t steps,
    const int64_t* __restrict lk, const int64_t* __restrict li, const int64_t* __restrict ti,
    const float* __restrict vd, const float* __restrict tm, const float* __restrict jt,
    const float* __restrict cam, const float* __restrict lp, const float* __restrict pi,
    const float* __restrict fr, const float* __restrict hf, const float* __restrict ch, const float* __restrict th,
    const float* __restrict isw, const float* __restrict col, const int64_t* __restrict gb,
    const float* __restrict gi, const float* __restrict st, const float* __restrict ss, const float* __restrict an,
    const float* __restrict texels, const int64_t* __restrict map_offset, const int64_t* __restrict map_rows,
    float* __restrict o, int threads) {
    // torch's thread count, passed in: the extension's OpenMP pool is not torch's own.
    #pragma omp parallel for schedule(dynamic, 4) num_threads(threads)
    for (int64_t a = 0; a < items; ++a) {
        const int64_t n = lk[a], l = li[a], t = ti[a], nl = n * lights + l;
        const float* R = fr + nl * 9;  // rows right, up, forward
        Item it;
        it.ox = cam[0] - lp[3 * l]; it.oy = cam[1] - lp[3 * l + 1]; it.oz = cam[2] - lp[3 * l + 2];
        const float ox = it.ox, oy = it.oy, oz = it.oz;
        const float c0 = ox * ox + oy * oy + oz * oz;
        it.fx = R[0] * ox + R[1] * oy + R[2] * oz;
        it.fy = R[3] * ox + R[4] * oy + R[5] * oz;
        it.fz = R[6] * ox + R[7] * oy + R[8] * oz;
        it.h = hf[nl]; it.tan_h = th[nl];
        it.ramp = isw[nl] > 0 ? isw[nl] : 1e9f;  // a hard edge as a very steep ramp, as march_fog
        const float g = an[n];
        it.hg_a = 1.0f + g * g; it.hg_b = 2.0f * g; it.hg_num = (1.0f - g * g) / (4.0f * kPi);
        it.sigma_t = st[n];
        const int64_t gob = gb[nl];
        it.gobo = gi + gob * gsize * gsize * channels;
        it.gsize = static_cast<int>(gsize); it.channels = static_cast<int>(channels);
        it.rows = texels != nullptr ? static_cast<int>(map_rows[l]) : 0;
        it.texels = it.rows > 0 ? texels + map_offset[l] : nullptr;
        const float cos_h = ch[nl];
        const float scale_l = pi[l] * ss[n];
        const float sr = col[3 * nl] * scale_l, sg = col[3 * nl + 1] * scale_l, sb = col[3 * nl + 2] * scale_l;
        // Pass 1: the cone interval of every ray of the tile, side by side in the vector
        // lanes (a tile whose rays all miss the cone costs only this).
        float ta_all[kMaxTile], tb_all[kMaxTile];
        const int64_t first = t * size;
        #pragma omp simd
        for (int64_t p = 0; p < size; ++p) {
            const int64_t px = first + p;
            const float vx = vd[3 * px], vy = vd[3 * px + 1], vz = vd[3 * px + 2];
            const float b = vx * ox + vy * oy + vz * oz;
            const float dz = R[6] * vx + R[7] * vy + R[8] * vz;
            float ta, tb;
            cone_interval(cos_h, it.fz, dz, c0, b, tm[px], ta, tb);
            ta_all[p] = ta;
            tb_all[p] = tb;
        }
        // Pass 2: the march, on the rays that cross the beam (relight's tb > ta).
        for (int64_t p = 0; p < size; ++p) {
            const float ta = ta_all[p], tb = tb_all[p];
            if (!(tb > ta)) continue;
            const int64_t px = first + p;
            const float vx = vd[3 * px], vy = vd[3 * px + 1], vz = vd[3 * px + 2];
            const float b = vx * ox + vy * oy + vz * oz;
            const float dx = R[0] * vx + R[1] * vy + R[2] * vz;
            const float dy = R[3] * vx + R[4] * vy + R[5] * vz;
            const float dz = R[6] * vx + R[7] * vy + R[8] * vz;
            const float* jk = jt + px * kmax;
            const int k = static_cast<int>(steps);
            float acc[3];
            if (gob == 0 && it.rows == 0) march_ray<false, false>(it, ta, tb, jk, k, dx, dy, dz, vx, vy, vz, b, acc);
            else if (gob == 0) march_ray<false, true>(it, ta, tb, jk, k, dx, dy, dz, vx, vy, vz, b, acc);
            else if (it.rows == 0) march_ray<true, false>(it, ta, tb, jk, k, dx, dy, dz, vx, vy, vz, b, acc);
            else march_ray<true, true>(it, ta, tb, jk, k, dx, dy, dz, vx, vy, vz, b, acc);
            float* dst = o + (a * size + p) * 3;
            dst[0] = acc[0] * sr;
            dst[1] = acc[1] * sg;
            dst[2] = acc[2] * sb;
        }
    }
}
"""

_BINDING = r"""
#include <torch/extension.h>

void fog_items_raw(
    int64_t items, int64_t size, int64_t kmax, int64_t gsize, int64_t channels, int64_t lights, int64_t steps,
    const int64_t* lk, const int64_t* li, const int64_t* ti, const float* vd, const float* tm, const float* jt,
    const float* cam, const float* lp, const float* pi, const float* fr, const float* hf, const float* ch,
    const float* th, const float* isw, const float* col, const int64_t* gb, const float* gi, const float* st,
    const float* ss, const float* an, const float* texels, const int64_t* map_offset, const int64_t* map_rows,
    float* o, int threads);

// (A, S, 3) fog of items; every tensor contiguous, float32 or int64 (see fused_fog_items).
torch::Tensor fog_items(
    torch::Tensor look, torch::Tensor light, torch::Tensor tile, torch::Tensor view_dirs, torch::Tensor t_max,
    torch::Tensor jitter, torch::Tensor camera_pos, torch::Tensor light_pos, torch::Tensor pass_intensity,
    torch::Tensor frame, torch::Tensor half, torch::Tensor cos_half, torch::Tensor tan_half,
    torch::Tensor inv_soft_width, torch::Tensor rgb, torch::Tensor gobo, torch::Tensor gobos,
    torch::Tensor sigma_t, torch::Tensor sigma_s, torch::Tensor anisotropy, torch::Tensor texels,
    torch::Tensor map_offset, torch::Tensor map_rows, int64_t lights, int64_t steps, int64_t threads) {
    TORCH_CHECK(view_dirs.size(1) <= 1024, "tiles of at most 1024 pixels");
    auto out = torch::zeros({look.size(0), view_dirs.size(1), 3}, view_dirs.options());
    fog_items_raw(look.size(0), view_dirs.size(1), jitter.size(2), gobos.size(1), gobos.size(3), lights, steps,
                  look.data_ptr<int64_t>(), light.data_ptr<int64_t>(), tile.data_ptr<int64_t>(),
                  view_dirs.data_ptr<float>(), t_max.data_ptr<float>(), jitter.data_ptr<float>(),
                  camera_pos.data_ptr<float>(), light_pos.data_ptr<float>(), pass_intensity.data_ptr<float>(),
                  frame.data_ptr<float>(), half.data_ptr<float>(), cos_half.data_ptr<float>(),
                  tan_half.data_ptr<float>(), inv_soft_width.data_ptr<float>(), rgb.data_ptr<float>(),
                  gobo.data_ptr<int64_t>(), gobos.data_ptr<float>(), sigma_t.data_ptr<float>(),
                  sigma_s.data_ptr<float>(), anisotropy.data_ptr<float>(),
                  texels.numel() ? texels.data_ptr<float>() : nullptr, map_offset.data_ptr<int64_t>(),
                  map_rows.data_ptr<int64_t>(), out.data_ptr<float>(), static_cast<int>(threads));
    return out;
}
"""

_MODULE = None
_PROBLEM: str | None = None


def _source(text: str) -> str:
    """The kernel's C++ with the shadow lookup's bias constants written in (kernel/shadow.py's)."""
    return text.replace("FOG_BIAS_REL", f"{FOG_BIAS_REL!r}f").replace("FOG_BIAS_M", f"{FOG_BIAS_M!r}f")


def _build():
    """The compiled module, built on first use (a minute or more once per machine)."""
    global _MODULE, _PROBLEM
    if _MODULE is None and _PROBLEM is None:
        from torch.utils.cpp_extension import load_inline

        try:
            _MODULE = load_inline(
                name="showrender_fused_fog", cpp_sources=[_BINDING, _source(_KERNEL)], functions=["fog_items"],
                extra_cflags=["-O3", "-fopenmp", "-march=native", "-ffast-math"],
                extra_ldflags=["-fopenmp", "-lmvec", "-lm"], verbose=False,
            )
        except Exception as err:  # noqa: BLE001 - any build failure means: march with the torch code
            text = [line for line in str(err).strip().splitlines() if line.strip()]
            _PROBLEM = f"{type(err).__name__}: {text[-1] if text else 'no reason given'}"
    return _MODULE


def fused_fog_problem() -> str | None:
    """None when the fused fog kernel is built (building it if needed), else why not, in one line."""
    if os.environ.get("SHOWRENDER_NO_FUSED_FOG"):
        return "SHOWRENDER_NO_FUSED_FOG is set"
    _build()
    return _PROBLEM


def fused_fog_items(scene, flat: dict, fog, look, light, tile, lights: int, steps: int) -> torch.Tensor:
    """(A, S, 3) fog of items (look, light, tile), as ``relight._shade_fog`` (CPU, float32).

    Lights with a distance map (``scene.shadow_rows`` > 0) fetch it; the float16 maps
    are widened to float32 for the kernel (what the torch code compares in).
    """
    module = _build()
    if module is None:
        raise RuntimeError(f"the fused fog kernel is not available: {_PROBLEM}")
    f32 = lambda x: x.contiguous().float()  # noqa: E731
    texels = getattr(scene, "shadow_texels", None)
    if texels is None:
        texels = torch.zeros(0)
        offset = rows = torch.zeros(scene.light_pos.shape[0], dtype=torch.long)
    else:
        offset, rows = scene.shadow_offset.contiguous(), scene.shadow_rows.contiguous()
    return module.fog_items(
        look.contiguous(), light.contiguous(), tile.contiguous(),
        f32(scene.view_dirs), f32(scene.t_max), f32(scene.jitter),
        f32(scene.camera_pos), f32(scene.light_pos), f32(scene.pass_intensity),
        f32(flat["frame"]), f32(flat["half"]), f32(flat["cos"]), f32(flat["tan"]), f32(flat["isw"]),
        f32(flat["rgb"]), flat["gobo"].contiguous(), f32(scene.gobos),
        f32(fog.sigma_t), f32(fog.sigma_s), f32(fog.anisotropy), f32(texels), offset, rows,
        int(lights), int(steps), torch.get_num_threads(),
    )
