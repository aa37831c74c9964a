"""The surface term fused into one pass per tile: a C++/OpenMP kernel built through torch.

``relight``'s eager surface term works on chunks of (look, light, tile) items
with about 25 torch operations, each reading and writing a temporary of
(items x pixels) values: the float32 copy of the half-float pass, the
positions, the local frame, the mask, the weight, the product, then an
``index_add_`` into a zeroed tile-order image that ``from_tiles`` copies
once more into image order. This kernel does the same maths per pixel in
registers. It groups the items by (look, tile), so that a tile's positions
are read once for all the lights lighting it and its sum is kept in a
3 kB buffer; per item it reads the half pass directly (F16C where the CPU
has it), compares cosines against the beam's edge and its fully lit core
(``acos`` only where some pixel of the tile lies in a soft beam's ramp),
looks the gobo up only for gobo beams and takes ``exp`` only with fog; then
it writes the (look, tile) once, in tile order (for the fog to add to) or
straight into the (N, H, W, 3) image, tiles no beam reaches included, so
the output is never zeroed or copied.

It is built once per machine with ``torch.utils.cpp_extension.load_inline``
(g++ with OpenMP; cached by torch under ``TORCH_EXTENSIONS_DIR``). Where it
cannot be built (no compiler), :func:`fused_surface_problem` says why in
one line and ``relight`` shades with the torch code, which stays the
reference of the maths (``relight._shade_surface``, ``beam.beam_mask``,
``beam.gobo_uv``, ``beam.sample_gobo``; ``tests/kernel/test_fused_surface.py``
holds this kernel to it). ``SHOWRENDER_NO_FUSED_SURFACE=1`` turns it off.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import platform

import torch

# Plain C++ (no torch headers): the maths, on raw arrays.
_KERNEL = r"""
#include <cmath>
#include <cstdint>
#include <cstring>
#include <algorithm>
#include <vector>
#if defined(__F16C__)
#include <immintrin.h>
#endif
#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace {

constexpr int64_t kMaxTile = 1024;  // pixels per tile the kernel holds (relight's TILE^2 = 256)

inline float clampf(float x, float lo, float hi) { return std::min(std::max(x, lo), hi); }

// IEEE half to float without F16C: normals, subnormals, infinities and NaN.
inline float half_to_float(uint16_t h) {
    const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
    const uint32_t expo = (h >> 10) & 0x1fu, mant = h & 0x3ffu;
    uint32_t bits;
    if (expo == 0) {
        float v = static_cast<float>(mant) * 5.9604644775390625e-8f;  // mant * 2^-24
        std::memcpy(&bits, &v, 4);
        bits |= sign;
    } else if (expo == 31) {
        bits = sign | 0x7f800000u | (mant << 13);
    } else {
        bits = sign | ((expo + 112u) << 23) | (mant << 13);
    }
    float out;
    std::memcpy(&out, &bits, 4);
    return out;
}

// n values of a pass (half or float) as float32 into dst.
inline void widen(const uint16_t* src, float* dst, int64_t n) {
    int64_t i = 0;
#if defined(__F16C__)
    for (; i + 8 <= n; i += 8)
        _mm256_storeu_ps(dst + i, _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i))));
#endif
    for (; i < n; ++i) dst[i] = half_to_float(src[i]);
}
inline void widen(const float* src, float* dst, int64_t n) { std::memcpy(dst, src, n * sizeof(float)); }

// What shading one item needs: its beam, fog and gobo.
struct Beam {
    float lx, ly, lz;         // the fixture, world
    const float* R;           // rows right, up, forward of the gobo frame
    float h, cos_h, isw, tan_h;
    float cos_core;           // cos((1 - softness) h): 1 at and inside it (2: no core)
    float r, g, b;            // intensity times colour
    float sigma_t;            // 0: no fog (exp(0) = 1, skipped)
    const float* gobo;        // (Sg, Sg, C) or null for open
    int gsize, channels;
};

// beam.gobo_uv and beam.sample_gobo (bilinear, edges clamped) times the weight w, the pass px
// and the colour into acc, only where lit; C = 1: a grey gobo (channel 0 for all three).
template <int C>
inline void shade_gobo(const Beam& bm, const float* __restrict pos, const float* __restrict w,
                       const float* __restrict px, int64_t size, float* __restrict acc) {
    const float* R = bm.R;
    const float* g = bm.gobo;
    const int gs = bm.gsize;
    const float scale = static_cast<float>(gs);
    // Every pixel, lit or not, side by side in the vector lanes (the texel loads are gathers):
    // a branch per pixel costs more than the lookups it would skip.
    #pragma omp simd
    for (int64_t p = 0; p < size; ++p) {
        const float rx = pos[3 * p] - bm.lx, ry = pos[3 * p + 1] - bm.ly, rz = pos[3 * p + 2] - bm.lz;
        const float x = R[0] * rx + R[1] * ry + R[2] * rz;
        const float y = R[3] * rx + R[4] * ry + R[5] * rz;
        const float z = R[6] * rx + R[7] * ry + R[8] * rz;
        const float half_over = 0.5f / (std::max(z, 1e-12f) * bm.tan_h);
        const float u = clampf(0.5f + x * half_over, 0.0f, 1.0f);
        const float v = clampf(0.5f - y * half_over, 0.0f, 1.0f);
        const float gx = u * scale - 0.5f, gy = v * scale - 0.5f;
        const float x0f = std::floor(gx), y0f = std::floor(gy);
        const float fx = gx - x0f, fy = gy - y0f;
        const int x0 = std::min(std::max(static_cast<int>(x0f), 0), gs - 1);
        const int y0 = std::min(std::max(static_cast<int>(y0f), 0), gs - 1);
        const int x1 = std::min(x0 + 1, gs - 1), y1 = std::min(y0 + 1, gs - 1);
        const float* t00 = g + (y0 * gs + x0) * C;
        const float* t01 = g + (y0 * gs + x1) * C;
        const float* t10 = g + (y1 * gs + x0) * C;
        const float* t11 = g + (y1 * gs + x1) * C;
        const float t0 = (t00[0] * (1 - fx) + t01[0] * fx) * (1 - fy) + (t10[0] * (1 - fx) + t11[0] * fx) * fy;
        const float t1 = C == 1 ? t0
            : (t00[C > 1] * (1 - fx) + t01[C > 1] * fx) * (1 - fy) + (t10[C > 1] * (1 - fx) + t11[C > 1] * fx) * fy;
        const float t2 = C == 1 ? t0
            : (t00[2 * (C > 1)] * (1 - fx) + t01[2 * (C > 1)] * fx) * (1 - fy)
              + (t10[2 * (C > 1)] * (1 - fx) + t11[2 * (C > 1)] * fx) * fy;
        acc[3 * p] += w[p] * t0 * px[3 * p] * bm.r;
        acc[3 * p + 1] += w[p] * t1 * px[3 * p + 1] * bm.g;
        acc[3 * p + 2] += w[p] * t2 * px[3 * p + 2] * bm.b;
    }
}

// relight._shade_surface of one item over a tile's `size` pixels, added into acc (size, 3).
template <typename PassT>
void shade_item(const Beam& bm, const float* __restrict pos, const float* __restrict tmax,
                const PassT* __restrict pass, int64_t size, float* __restrict acc) {
    alignas(32) float cosv[kMaxTile], dist[kMaxTile], w[kMaxTile], px[3 * kMaxTile];
    const float* R = bm.R;
    // The cosine to the axis and the distance of every pixel (beam_mask's argument).
    int ramp = 0, lit = 0;
    #pragma omp simd reduction(+:ramp, lit)
    for (int64_t p = 0; p < size; ++p) {
        const float rx = pos[3 * p] - bm.lx, ry = pos[3 * p + 1] - bm.ly, rz = pos[3 * p + 2] - bm.lz;
        const float d = std::sqrt(rx * rx + ry * ry + rz * rz);
        const float z = R[6] * rx + R[7] * ry + R[8] * rz;
        const float c = z / std::max(d, 1e-12f);
        cosv[p] = c;
        dist[p] = d;
        ramp += (c >= bm.cos_h && c < bm.cos_core) ? 1 : 0;
        lit += c >= bm.cos_h ? 1 : 0;
    }
    if (lit == 0) return;  // the culling's sphere touched the cone, no pixel is in it
    // beam.beam_mask: 0 outside the cone (cos < cos h), 1 in the core, the ramp in angle.
    if (bm.isw > 0 && ramp > 0) {
        #pragma omp simd
        for (int64_t p = 0; p < size; ++p) {
            const float c = cosv[p];
            const float soft = clampf((bm.h - std::acos(clampf(c, -1.0f, 1.0f))) * bm.isw, 0.0f, 1.0f);
            w[p] = c >= bm.cos_h ? (c >= bm.cos_core ? 1.0f : soft) : 0.0f;
        }
    } else {
        #pragma omp simd
        for (int64_t p = 0; p < size; ++p) w[p] = cosv[p] >= bm.cos_h ? 1.0f : 0.0f;
    }
    // Fog's extinction along light -> surface -> camera.
    if (bm.sigma_t != 0.0f) {
        #pragma omp simd
        for (int64_t p = 0; p < size; ++p) w[p] *= std::exp(-bm.sigma_t * (dist[p] + tmax[p]));
    }
    widen(pass, px, 3 * size);
    if (bm.gobo == nullptr) {
        #pragma omp simd
        for (int64_t p = 0; p < size; ++p) {
            acc[3 * p] += w[p] * px[3 * p] * bm.r;
            acc[3 * p + 1] += w[p] * px[3 * p + 1] * bm.g;
            acc[3 * p + 2] += w[p] * px[3 * p + 2] * bm.b;
        }
        return;
    }
    if (bm.channels == 1) shade_gobo<1>(bm, pos, w, px, size, acc);
    else shade_gobo<3>(bm, pos, w, px, size, acc);
}

// The output is new memory, tens of MB (a 1280x720 look is 11 MB), written once: touching it
// in 4 kB pages costs more than the shading (the kernel zeroes each page on its first write).
// Ask Linux for 2 MB pages where transparent huge pages are on "madvise" (a hint; ignored
// where they are off or not Linux).
inline void prefer_huge_pages(float* p, int64_t count) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const uintptr_t huge = uintptr_t{1} << 21;
    const uintptr_t lo = (reinterpret_cast<uintptr_t>(p) + huge - 1) & ~(huge - 1);
    const uintptr_t hi = (reinterpret_cast<uintptr_t>(p + count)) & ~(huge - 1);
    if (hi > lo) madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
#else
    (void)p; (void)count;
#endif
}

}  // namespace

// The surface term of items (look, light, tile) into out: tile order (N * Nt, S, 3), or
// with image_order the (N, H, W, 3) image, every value written (no beam: 0).
template <typename PassT>
void surface_raw(
    int64_t items, int64_t looks, int64_t tiles, int64_t size, int64_t lights,
    const int64_t* __restrict lk, const int64_t* __restrict li, const int64_t* __restrict ti,
    const float* __restrict pos, const float* __restrict tm, const PassT* __restrict passes,
    const int64_t* __restrict light_index, const float* __restrict lp,
    const float* __restrict fr, const float* __restrict hf, const float* __restrict ch,
    const float* __restrict th, const float* __restrict isw, const float* __restrict col,
    const int64_t* __restrict gb, const float* __restrict gi, int64_t gsize, int64_t channels,
    const float* __restrict st, float* __restrict out, bool image_order, int64_t height, int64_t width,
    int64_t edge, int threads) {
    // The items of each (look, tile), in their order (a counting sort).
    const int64_t groups = looks * tiles;
    std::vector<int64_t> start(groups + 1, 0), order(items);
    for (int64_t a = 0; a < items; ++a) ++start[lk[a] * tiles + ti[a] + 1];
    for (int64_t g = 0; g < groups; ++g) start[g + 1] += start[g];
    {
        std::vector<int64_t> fill(start.begin(), start.end() - 1);
        for (int64_t a = 0; a < items; ++a) order[fill[lk[a] * tiles + ti[a]]++] = a;
    }
    const int64_t tiles_x = (width + edge - 1) / edge;
    prefer_huge_pages(out, image_order ? looks * height * width * 3 : groups * size * 3);
    // torch's thread count, passed in: the extension's OpenMP pool is not torch's own.
    #pragma omp parallel for schedule(dynamic, 16) num_threads(threads)
    for (int64_t gi_ = 0; gi_ < groups; ++gi_) {
        const int64_t n = gi_ / tiles, t = gi_ % tiles;
        alignas(32) float acc[3 * kMaxTile];
        float* dst = image_order ? acc : out + gi_ * size * 3;  // tile order: sum in place
        std::fill(dst, dst + 3 * size, 0.0f);
        for (int64_t j = start[gi_]; j < start[gi_ + 1]; ++j) {
            const int64_t a = order[j], l = li[a], nl = n * lights + l;
            Beam bm;
            bm.lx = lp[3 * l]; bm.ly = lp[3 * l + 1]; bm.lz = lp[3 * l + 2];
            bm.R = fr + nl * 9;
            bm.h = hf[nl]; bm.cos_h = ch[nl]; bm.isw = isw[nl]; bm.tan_h = th[nl];
            // The core ends where (h - theta) isw reaches 1; float cos of it in double, as the
            // ramp there is within rounding of 1 either way.
            const double core = static_cast<double>(bm.h) - (bm.isw > 0 ? 1.0 / bm.isw : 0.0);
            bm.cos_core = (bm.isw > 0 && core > 0) ? static_cast<float>(std::cos(core)) : 2.0f;
            bm.r = col[3 * nl]; bm.g = col[3 * nl + 1]; bm.b = col[3 * nl + 2];
            bm.sigma_t = st != nullptr ? st[n] : 0.0f;
            bm.gobo = gb[nl] > 0 ? gi + gb[nl] * gsize * gsize * channels : nullptr;
            bm.gsize = static_cast<int>(gsize); bm.channels = static_cast<int>(channels);
            shade_item<PassT>(bm, pos + t * size * 3, tm + t * size,
                              passes + (light_index[l] * tiles + t) * size * 3, size, dst);
        }
        if (image_order) {  // tile t's rows into the image, clipped at its right and bottom edges
            const int64_t y0 = (t / tiles_x) * edge, x0 = (t % tiles_x) * edge;
            const int64_t cols = std::min(edge, width - x0);
            for (int64_t r = 0; r < edge && y0 + r < height; ++r)
                std::memcpy(out + ((n * height + y0 + r) * width + x0) * 3, acc + r * edge * 3,
                            cols * 3 * sizeof(float));
        }
    }
}

"""

_BINDING = r"""
// The C entry point, on raw addresses (torch tensors' data_ptr(), checked by fused_surface).
// No torch or pybind11 headers: a fresh machine builds this in seconds; it is called through
// ctypes, which releases the GIL while it runs (the render's writer threads keep going).
extern "C" void showrender_surface(
    int64_t items, int64_t looks, int64_t tiles, int64_t size, int64_t lights, const int64_t* lk,
    const int64_t* li, const int64_t* ti, const float* pos, const float* tm, const void* passes, int half_pass,
    const int64_t* light_index, const float* lp, const float* fr, const float* hf, const float* ch,
    const float* th, const float* isw, const float* col, const int64_t* gb, const float* gi, int64_t gsize,
    int64_t channels, const float* st, float* out, int image_order, int64_t height, int64_t width, int64_t edge,
    int threads) {
    if (half_pass)
        surface_raw(items, looks, tiles, size, lights, lk, li, ti, pos, tm, static_cast<const uint16_t*>(passes),
                    light_index, lp, fr, hf, ch, th, isw, col, gb, gi, gsize, channels, st, out, image_order != 0,
                    height, width, edge, threads);
    else
        surface_raw(items, looks, tiles, size, lights, lk, li, ti, pos, tm, static_cast<const float*>(passes),
                    light_index, lp, fr, hf, ch, th, isw, col, gb, gi, gsize, channels, st, out, image_order != 0,
                    height, width, edge, threads);
}
"""

# showrender_surface's arguments in order: sizes and flags as C integers, arrays as addresses.
_I64, _PTR, _INT = ctypes.c_int64, ctypes.c_void_p, ctypes.c_int
_ARGTYPES = [_I64] * 5 + [_PTR] * 6 + [_INT] + [_PTR] * 10 + [_I64] * 2 + [_PTR] * 2 + [_INT] + [_I64] * 3 + [_INT]
_MODULE = None  # the entry point, once built
_PROBLEM: str | None = None


def cpu_tag(cpuinfo: str | None = None) -> str:
    """8 hex digits naming this CPU's model and instruction sets (``/proc/cpuinfo``'s first
    processor, else ``platform.processor()``), part of the build's name: the kernel is built
    with ``-march=native``, and a build cache shared by several machines (a render farm's
    home directory) must not hand one CPU's build to another (an illegal instruction)."""
    if cpuinfo is None:
        try:
            with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
                cpuinfo = f.read(1 << 16)
        except OSError:
            cpuinfo = platform.processor()
    first = cpuinfo.split("\n\n", 1)[0]
    keys = ("model name", "flags", "Features", "CPU implementer", "CPU part")
    wanted = [line for line in first.splitlines() if line.split(":", 1)[0].strip() in keys]
    text = "\n".join([platform.machine(), *wanted]) if wanted else platform.machine() + first
    return hashlib.sha1(text.encode()).hexdigest()[:8]


def build_name(base: str, sources: list[str]) -> str:
    """The extension's name in torch's build cache: ``base``, the :func:`cpu_tag` and 8 hex
    digits of the C++ sources. torch keeps one build folder per name and rebuilds it when the
    sources change; two versions of showrender sharing a cache (a render farm's home, an
    upgrade while a render runs) would otherwise rebuild that one folder in turn and one
    could load the other's library, whose arguments differ."""
    digest = hashlib.sha1("\0".join(sources).encode()).hexdigest()[:8]
    return f"{base}_{cpu_tag()}_{digest}"


def load_entry(base: str, sources: list[str], cflags: list[str], ldflags: list[str], symbol: str,
               argtypes: list) -> tuple[ctypes._CFuncPtr | None, str | None]:
    """Build the C++ ``sources`` into a library (or load it from torch's cache under
    ``TORCH_EXTENSIONS_DIR``, named by :func:`build_name`) and return ``(entry, None)``, its C
    function ``symbol`` taking ``argtypes`` and returning nothing; or ``(None, why not)`` in
    one line when it cannot be built (no compiler, a compile error): the caller then runs the
    torch code. No torch or pybind11 headers, so a build takes seconds; the function is
    called through ctypes, which releases the GIL while it runs. The fused surface, fog and
    upsample kernels are built by this one function."""
    from torch.utils.cpp_extension import load_inline

    try:
        path = load_inline(name=build_name(base, sources), cpp_sources=sources, no_implicit_headers=True,
                           is_python_module=False, extra_cflags=cflags, extra_ldflags=ldflags, verbose=False)
        entry = getattr(ctypes.CDLL(path), symbol)
        entry.argtypes = argtypes
        entry.restype = None
        return entry, None
    except Exception as err:  # noqa: BLE001 - any build failure means: the torch code
        text = [line for line in str(err).strip().splitlines() if line.strip()]
        return None, f"{type(err).__name__}: {text[-1] if text else 'no reason given'}"


def _build():
    """The compiled library's entry point, built on first use (once per machine, some seconds; see
    docs/rendering.md)."""
    global _MODULE, _PROBLEM
    if _MODULE is None and _PROBLEM is None:
        _MODULE, _PROBLEM = load_entry("showrender_fused_surface", [_KERNEL, _BINDING],
                                       ["-O3", "-fopenmp", "-march=native", "-ffast-math"],
                                       ["-fopenmp", "-lmvec", "-lm"], "showrender_surface", _ARGTYPES)
    return _MODULE


def fused_surface_problem() -> str | None:
    """None when the fused surface kernel is built (building it if needed), else why not, in one line."""
    if os.environ.get("SHOWRENDER_NO_FUSED_SURFACE"):
        return "SHOWRENDER_NO_FUSED_SURFACE is set"
    _build()
    return _PROBLEM


def check_items(look: torch.Tensor, light: torch.Tensor, tile: torch.Tensor, looks: int, lights: int, tiles: int,
                gobo: torch.Tensor, gobo_count: int) -> None:
    """ValueError unless every item (``look``, ``light``, ``tile``: (A,) long) lies within
    ``looks`` x ``lights`` x ``tiles`` and its beam's gobo (``gobo``: (N * L,) long) within a
    stack of ``gobo_count``: what the fused surface and fog kernels read by raw address."""
    if look.numel() == 0:
        return
    if min(int(look.min()), int(light.min()), int(tile.min())) < 0 or int(look.max()) >= looks \
            or int(light.max()) >= lights or int(tile.max()) >= tiles:
        raise ValueError(f"items outside {looks} looks x {lights} lights x {tiles} tiles")
    if int(gobo[look * lights + light].max()) >= gobo_count:
        raise ValueError("a gobo index past the gobo stack")


def fused_surface(scene, flat: dict, items: torch.Tensor, looks: int, lights: int,
                  sigma_t: torch.Tensor | None, image_order: bool) -> torch.Tensor:
    """The surface term of ``items`` (A, 3) long (look, light, tile), as ``relight``'s loop
    over ``relight._shade_surface`` (CPU, float32 maths).

    Args:
        scene: the ``relight.SceneTensors`` (positions float32, passes float16 or float32).
        flat: ``relight._flat_beams`` of the (N, L) beams; looks, lights: N and L.
        sigma_t: (N,) 1/m per look, or None for no fog.
        image_order: return the (N, H, W, 3) image; else (N * Nt, S, 3) tile order.
    """
    module = _build()
    if module is None:
        raise RuntimeError(f"the fused surface kernel is not available: {_PROBLEM}")
    f32 = lambda x: x.detach().contiguous().float()  # noqa: E731
    long = lambda x: x.detach().contiguous().long()  # noqa: E731
    passes = scene.passes.detach()
    if passes.dtype not in (torch.float16, torch.float32):
        passes = passes.float()
    positions, t_max = f32(scene.positions), f32(scene.t_max)
    tiles, size = positions.shape[:2]
    edge = math.isqrt(size)
    if edge * edge != size or size > 1024 or passes.shape[1:3] != (tiles, size) or t_max.shape != (tiles, size):
        raise ValueError(f"square tiles of at most 1024 pixels with passes in their order expected, found "
                         f"positions {tuple(positions.shape)}, passes {tuple(passes.shape)}")
    # Every tensor the kernel reads, kept alive (and contiguous) for the call.
    keep = dict(
        look=long(items[:, 0]), light=long(items[:, 1]), tile=long(items[:, 2]), positions=positions, t_max=t_max,
        passes=passes.contiguous(), light_index=long(scene.light_index), light_pos=f32(scene.light_pos),
        frame=f32(flat["frame"]), half=f32(flat["half"]), cos=f32(flat["cos"]), tan=f32(flat["tan"]),
        isw=f32(flat["isw"]), rgb=f32(flat["rgb"]), gobo=long(flat["gobo"]), gobos=f32(scene.gobos),
    )
    if keep["frame"].shape[0] != looks * lights or keep["gobos"].ndim != 4:
        raise ValueError(f"beams for {looks} x {lights} and gobos (G, Sg, Sg, C) expected")
    check_items(keep["look"], keep["light"], keep["tile"], looks, lights, tiles, keep["gobo"], keep["gobos"].shape[0])
    if keep["light_index"].shape != (lights,) or (lights and int(keep["light_index"].max()) >= passes.shape[0]):
        raise ValueError("no pass index per light, or one past the passes")
    sigma = f32(sigma_t) if sigma_t is not None else None
    if sigma is not None and sigma.shape[0] != looks:
        raise ValueError(f"sigma_t for {sigma.shape[0]} looks, {looks} expected")
    shape = (looks, scene.height, scene.width, 3) if image_order else (looks * tiles, size, 3)
    out = torch.empty(shape, dtype=torch.float32)
    k, g = keep, keep["gobos"]
    module(
        items.shape[0], int(looks), tiles, size, int(lights), k["look"].data_ptr(), k["light"].data_ptr(),
        k["tile"].data_ptr(), positions.data_ptr(), t_max.data_ptr(), k["passes"].data_ptr(),
        k["passes"].dtype == torch.float16, k["light_index"].data_ptr(), k["light_pos"].data_ptr(),
        k["frame"].data_ptr(), k["half"].data_ptr(), k["cos"].data_ptr(), k["tan"].data_ptr(), k["isw"].data_ptr(),
        k["rgb"].data_ptr(), k["gobo"].data_ptr(), g.data_ptr(), g.shape[1], g.shape[3],
        sigma.data_ptr() if sigma is not None else 0, out.data_ptr(), bool(image_order), int(scene.height),
        int(scene.width), edge, torch.get_num_threads(),
    )
    return out
