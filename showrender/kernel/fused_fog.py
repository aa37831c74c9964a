"""The fog term fused into one pass per item: a C++/OpenMP kernel built through torch.

``relight``'s eager fog works on whole chunks of rays at a time: each of the
about 30 operations of the cone interval and the march reads and writes a
temporary of (rays x steps) floats, so the CPU moves about a kilobyte per ray
for about 500 floating-point operations. This kernel does the same maths per
(look, light, tile) item in registers and small per-thread arrays: the cone
interval of the tile's rays side by side in the vector lanes, the rays that
cross the beam gathered into one array per quantity, then the K jittered
steps one after the other with those rays side by side in the lanes (the
gobo's bilinear and the distance map's 2x2 lookups as gathers), scaled and
added straight into the image. Open beams skip the gobo, lights without a
map the lookup, grey gobos fetch one channel (six template variants). For a
light with a map, how lit each sample is comes first, for all of an item's
steps (``shadow_factors``), and the march weighs each sample by it: the ray
runs (kernel/shadow.py "Ray runs", made here once per fixture position and
camera) settle most samples with a few compares and no lookup; the others,
in one list, go to the bound table made here on first use (kernel/shadow.py
"Bounds": one division finds a sample's cube cell, whose minimum and maximum
settle many as exactly lit or exactly shadowed), and only those left pay for
the filter's atan2, acos and four texels.

The transcendental functions (acos, atan2, exp) are branch-free polynomials
written here (Cephes' single-precision ones, errors of a few 1e-7), so that
every loop vectorises: a call of glibc's scalar ``atan2f`` kept the whole
shadowed march scalar. Float16 maps are read as stored, each texel widened
as it is fetched (the torch code compares in float32 too).

It is built once per machine with ``torch.utils.cpp_extension.load_inline``
(g++ with OpenMP; cached by torch under ``TORCH_EXTENSIONS_DIR``). Where it
cannot be built (no compiler), :func:`fused_fog_problem` says why in one line
and the caller marches with the torch code. The maths is the torch code's
(``fog.cone_interval``, ``fog.march_fog`` and ``shadow.shadow_lookup``, the
reference the tests hold this kernel to); comments below name the function
of the torch code each part follows.
"""

from __future__ import annotations

import ctypes
import os
import platform
import weakref

import torch

from showrender.kernel.fused_surface import check_items, load_entry
from showrender.kernel.shadow import BOUND_CELL_ROWS, FOG_BIAS_M, FOG_BIAS_REL, bound_cells

# Plain C++ (no torch headers): the maths, on raw float32 arrays.
_KERNEL = r"""
#include <cmath>
#include <cstdint>
#include <cstring>
#include <algorithm>
#include <vector>
#if defined(__AVX__)
#include <immintrin.h>
#endif

// Inlined whatever gcc's heuristics say: a call left in a `#pragma omp simd` loop keeps it scalar.
#define SR_INLINE inline __attribute__((always_inline))
#define SR_INLINE_LAMBDA __attribute__((always_inline))

namespace {

constexpr float kBig = 1e30f;
constexpr float kMinDistance = 0.01f;   // fog.MIN_DISTANCE
constexpr float kPi = 3.14159265358979323846f;
constexpr int kMaxTile = 1024;          // pixels per tile the kernel holds (relight's TILE^2 = 256)

inline float clampf(float x, float lo, float hi) { return std::min(std::max(x, lo), hi); }

inline float from_bits(uint32_t u) { float f; std::memcpy(&f, &u, 4); return f; }

// ---- Branch-free float32 maths, so that the march's loops vectorise with no library call ----
// (glibc's vector acosf/expf cover only some of them, and a scalar atan2f call keeps a whole
// loop scalar). The polynomials are Cephes' single-precision ones: errors of a few 1e-7.

// acos on [-1, 1]: pi/2 - asin(x) near 0, 2 asin(sqrt((1 - |x|) / 2)) near +-1 (exact 1 - |x|
// there, so small angles off the beam axis keep their precision).
SR_INLINE float acos_poly(float x) {
    const float a = std::fabs(x);
    const bool big = a > 0.5f;
    const float z = big ? 0.5f * (1.0f - a) : a * a;
    const float s = big ? std::sqrt(z) : a;
    const float asin_s = ((((4.2163199048e-2f * z + 2.4181311049e-2f) * z + 4.5470025998e-2f) * z
                           + 7.4953002686e-2f) * z + 1.6666752422e-1f) * z * s + s;
    const float r = big ? 2.0f * asin_s : 0.5f * kPi - asin_s;
    return x < 0 ? kPi - r : r;
}

// atan2(y, x) in [-pi, pi]: the atan of min / max in [0, 1], reduced once more above tan(pi / 8).
SR_INLINE float atan2_poly(float y, float x) {
    const float ax = std::fabs(x), ay = std::fabs(y);
    const float t = std::min(ax, ay) / std::max(std::max(ax, ay), 1e-30f);
    const bool mid = t > 0.4142135623730950f;
    const float u = mid ? (t - 1.0f) / (t + 1.0f) : t;
    const float z = u * u;
    float a = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z
               - 3.33329491539e-1f) * z * u + u;
    a = mid ? a + 0.25f * kPi : a;
    a = ay > ax ? 0.5f * kPi - a : a;
    a = x < 0 ? kPi - a : a;
    return y < 0 ? -a : a;
}

// exp(x) for x <= 0 (the fog's transmittance): 2^n e^f with |f| <= ln(2) / 2; below -87 (where
// float32 underflows) it returns about 1e-38 instead of a denormal.
SR_INLINE float exp_neg(float x) {
    x = std::max(x, -87.0f);
    const float n = std::floor(x * 1.44269504088896341f + 0.5f);
    const float f = x - n * 0.693359375f + n * 2.12194440e-4f;  // ln 2 in two parts
    const float p = (((((1.9875691500e-4f * f + 1.3981999507e-3f) * f + 8.3334519073e-3f) * f
                       + 4.1665795894e-2f) * f + 1.6666665459e-1f) * f + 5.0000001201e-1f) * f * f + f + 1.0f;
    return p * from_bits(static_cast<uint32_t>(static_cast<int32_t>(n) + 127) << 23);
}

// IEEE half (the maps' storage) to float, exactly: zero, subnormals, inf ("nothing hit") and NaN.
SR_INLINE float half_to_float(uint32_t h) {
    const uint32_t bits = (h & 0x7fffu) << 13;
    const uint32_t exp = bits & 0x0f800000u;
    float mag = from_bits(bits + (112u << 23));                               // normal: rebias
    mag = exp == 0x0f800000u ? from_bits(bits | 0x7f800000u) : mag;            // inf, NaN
    mag = exp == 0 ? from_bits(bits + (113u << 23)) - 6.103515625e-05f : mag;  // zero, subnormal
    return (h & 0x8000u) ? -mag : mag;
}

// A map's texel i, float32 or half. A half is read through the aligned 32-bit word that holds
// it: the vectoriser gathers 32-bit words, not 16-bit ones (the maps come in even sizes, 2 H^2,
// and start at even offsets, so the word never leaves the buffer).
SR_INLINE float texel(const float* t, int i) { return t[i]; }
SR_INLINE float texel(const uint16_t* t, int i) {
    const uint32_t word = reinterpret_cast<const uint32_t*>(t)[i >> 1];
    return half_to_float(word >> ((i & 1) * 16));
}

// shadow.cube_cell: the bound-table cell (face * n + v) * n + u of a direction (not zero).
SR_INLINE int cube_cell(float wx, float wy, float wz, int n) {
    const float ax = std::fabs(wx), ay = std::fabs(wy), az = std::fabs(wz);
    const bool on_z = az >= ax && az >= ay, on_y = !on_z && ay >= ax;
    const float major = on_z ? wz : (on_y ? wy : wx);
    const float a = (on_z || on_y) ? wx : wy, b = on_z ? wy : wz;
    const int face = (on_z ? 4 : (on_y ? 2 : 0)) + (major < 0 ? 1 : 0);
    const float scale = 0.5f * static_cast<float>(n) / std::max(std::fabs(major), 1e-30f);
    const float half_n = 0.5f * static_cast<float>(n);
    const int u = std::min(std::max(static_cast<int>(a * scale + half_n), 0), n - 1);
    const int v = std::min(std::max(static_cast<int>(b * scale + half_n), 0), n - 1);
    return (face * n + v) * n + u;
}

// The bound table of one map (shadow.py: "Bounds"): for each cube cell, the minimum and the
// maximum of every texel the 2x2 filter may read for a direction inside it, (6, n, n, 2) float.
// The cell's image in texel coordinates lies in the box of its boundary's image: longitude
// and latitude have no extremum inside a cell without a pole (the four cells with a pole at a
// corner take every longitude). Along a side (a great-circle arc) longitude is monotonic, so
// the corners give its range; latitude is not, so z / |w| (monotonic in it) is taken at 17
// points a side. In double; the box is widened by a tenth of a texel (the arcs' sag between
// points and the kernel's float32 coordinates are far less), then by the filter's second
// column and row.
template <typename Texel>
void bound_table(const Texel* t, int rows, int n, float* out, int threads) {
    const int width = 2 * rows, points = 16;
    const double scale = rows / 3.14159265358979323846, margin = 0.1;
    auto direction = [](int face, double a, double b, double& x, double& y, double& z) {
        const double one = face % 2 == 0 ? 1.0 : -1.0;
        x = face < 2 ? one : a; y = face < 2 ? a : (face < 4 ? one : b); z = face < 4 ? b : one;
    };
    auto column = [&](int face, double a, double b) {  // direction_texel's, less 0.5
        double x, y, z;
        direction(face, a, b, x, y, z);
        return std::atan2(y, x) * scale + (rows - 0.5);
    };
    #pragma omp parallel for num_threads(threads) schedule(dynamic, 64)
    for (int64_t cell = 0; cell < 6 * static_cast<int64_t>(n) * n; ++cell) {
        const int face = static_cast<int>(cell / (static_cast<int64_t>(n) * n));
        const int v = static_cast<int>((cell / n) % n), u = static_cast<int>(cell % n);
        const double a0 = -1.0 + 2.0 * u / n, a1 = -1.0 + 2.0 * (u + 1) / n;
        const double b0 = -1.0 + 2.0 * v / n, b1 = -1.0 + 2.0 * (v + 1) / n;
        const double centre = column(face, 0.5 * (a0 + a1), 0.5 * (b0 + b1));
        double dmin = 1e300, dmax = -1e300;
        for (int corner = 0; corner < 4; ++corner) {
            double d = std::fmod(column(face, corner & 1 ? a1 : a0, corner & 2 ? b1 : b0) - centre + 0.5 * width,
                                 static_cast<double>(width));
            d = (d < 0 ? d + width : d) - 0.5 * width;  // unwrapped, relative to the centre
            dmin = std::min(dmin, d); dmax = std::max(dmax, d);
        }
        double zmin = 2.0, zmax = -2.0;  // z / |w| along the sides
        for (int side = 0; side < 4; ++side) {
            for (int q = 0; q <= points; ++q) {
                const double f = static_cast<double>(q) / points;
                const double a = side < 2 ? a0 + f * (a1 - a0) : (side == 2 ? a0 : a1);
                const double b = side < 2 ? (side == 0 ? b0 : b1) : b0 + f * (b1 - b0);
                double x, y, z;
                direction(face, a, b, x, y, z);
                const double sine = z / std::sqrt(x * x + y * y + z * z);
                zmin = std::min(zmin, sine); zmax = std::max(zmax, sine);
            }
        }
        const double ymin = std::acos(std::min(zmax, 1.0)) * scale - 0.5;  // row = acos(z / |w|) H / pi - 0.5
        const double ymax = std::acos(std::max(zmin, -1.0)) * scale - 0.5;
        int64_t first = static_cast<int64_t>(std::floor(centre + dmin - margin));
        int64_t span = static_cast<int64_t>(std::floor(centre + dmax + margin)) + 2 - first;  // and the next column
        const bool pole = face >= 4 && a0 <= 0 && a1 >= 0 && b0 <= 0 && b1 >= 0;
        if (pole || span >= width) { first = 0; span = width; }
        first = ((first % width) + width) % width;
        const int r0 = static_cast<int>(std::min(std::max(std::floor(ymin - margin), 0.0), rows - 1.0));
        const int r1 = static_cast<int>(std::min(std::max(std::floor(ymax + margin) + 1.0, 0.0), rows - 1.0));
        float lo = kBig * 1e8f, hi = -kBig * 1e8f;  // +-inf under -ffast-math's rules: a big finite
        for (int r = r0; r <= r1; ++r) {
            for (int64_t c = 0; c < span; ++c) {
                const int64_t col = first + c < width ? first + c : first + c - width;
                const float value = texel(t, static_cast<int>(r * static_cast<int64_t>(width) + col));
                lo = std::min(lo, value); hi = std::max(hi, value);
            }
        }
        out[2 * cell] = lo;
        out[2 * cell + 1] = hi;
    }
}

// ---- Ray runs (shadow.py "Ray runs"): where along each camera ray every point is exactly lit or shadowed ----
// The least texel of boxes of one map. Small boxes (the pieces of a ray near a surface or a shadow's
// edge) read the texels or the least of each 4 x 4 or 16 x 16 window at every position (a few
// windows cover the box, a little more than it at most); large ones a pyramid, whose level l holds
// the least of each aligned 2^l x 2^l block (partial blocks at the right and bottom edges take
// what they have): four blocks at the level as large as the box cover it, up to twice its size.
struct MinPyramid {
    int rows, width;
    std::vector<std::vector<float>> level;  // level[l]: (ceil(rows / 2^l), ceil(width / 2^l)) row-major
    std::vector<int> lrows, lcols;
    std::vector<float> window4, window16;  // (rows, width): least of [r, r + w) x [c, c + w), clipped

    // negate: the pyramid of minus the texels (its minima are minus the maxima)
    template <typename Texel>
    MinPyramid(const Texel* t, int rows_, int threads, bool negate) : rows(rows_), width(2 * rows_) {
        level.emplace_back(static_cast<size_t>(rows) * width);
        lrows.push_back(rows); lcols.push_back(width);
        #pragma omp parallel for num_threads(threads)
        for (int64_t i = 0; i < static_cast<int64_t>(rows) * width; ++i) {
            const float value = texel(t, static_cast<int>(i));
            level[0][i] = negate ? -value : value;
        }
        while (lrows.back() > 1 || lcols.back() > 1) {
            const int pr = lrows.back(), pc = lcols.back(), nr = (pr + 1) / 2, nc = (pc + 1) / 2;
            std::vector<float> next(static_cast<size_t>(nr) * nc);
            const std::vector<float>& prev = level.back();
            for (int r = 0; r < nr; ++r)
                for (int c = 0; c < nc; ++c) {
                    float m = prev[(2 * r) * static_cast<size_t>(pc) + 2 * c];
                    if (2 * c + 1 < pc) m = std::min(m, prev[(2 * r) * static_cast<size_t>(pc) + 2 * c + 1]);
                    if (2 * r + 1 < pr) {
                        m = std::min(m, prev[(2 * r + 1) * static_cast<size_t>(pc) + 2 * c]);
                        if (2 * c + 1 < pc) m = std::min(m, prev[(2 * r + 1) * static_cast<size_t>(pc) + 2 * c + 1]);
                    }
                    next[static_cast<size_t>(r) * nc + c] = m;
                }
            level.push_back(std::move(next)); lrows.push_back(nr); lcols.push_back(nc);
        }
        window4 = windows(level[0], 4, threads);
        window16 = windows(window4, 4, threads, 4);
    }

    // From `base`, the least of each base window (spacing `step` texels) over `count` of them a side:
    // windows of count x step texels (clipped at the map's edges; columns do not wrap).
    std::vector<float> windows(const std::vector<float>& base, int count, int threads, int step = 1) const {
        std::vector<float> across(base.size()), out(base.size());
        #pragma omp parallel for num_threads(threads)
        for (int r = 0; r < rows; ++r)
            for (int c = 0; c < width; ++c) {
                float m = base[static_cast<size_t>(r) * width + c];
                for (int k = 1; k < count && c + k * step < width; ++k)
                    m = std::min(m, base[static_cast<size_t>(r) * width + c + k * step]);
                across[static_cast<size_t>(r) * width + c] = m;
            }
        #pragma omp parallel for num_threads(threads)
        for (int r = 0; r < rows; ++r)
            for (int c = 0; c < width; ++c) {
                float m = across[static_cast<size_t>(r) * width + c];
                for (int k = 1; k < count && r + k * step < rows; ++k)
                    m = std::min(m, across[static_cast<size_t>(r + k * step) * width + c]);
                out[static_cast<size_t>(r) * width + c] = m;
            }
        return out;
    }

    // The least texel of rows r0..r1 and columns c0..c1 (inclusive, inside the map), or less.
    float box(int r0, int r1, int c0, int c1) const {
        const int er = r1 - r0 + 1, ec = c1 - c0 + 1;
        for (int w : {1, 4, 16}) {  // the finest windows of which a dozen cover the box
            const int nr = (er + w - 1) / w, nc = (ec + w - 1) / w;
            if (nr * nc > (w == 1 ? 16 : 12)) continue;
            const std::vector<float>& m = w == 1 ? level[0] : (w == 4 ? window4 : window16);
            float v = m[static_cast<size_t>(r0) * width + c0];
            for (int i = 0; i < nr; ++i)
                for (int j = 0; j < nc; ++j)
                    v = std::min(v, m[static_cast<size_t>(r0 + i * w) * width + c0 + j * w]);
            return v;
        }
        const int extent = std::max(r1 - r0, c1 - c0) + 1;
        int l = 0;
        while ((1 << l) < extent) ++l;  // blocks of 2^l: the box spans at most two a side
        l = std::min(l, static_cast<int>(level.size()) - 1);
        const std::vector<float>& m = level[l];
        const int nc = lcols[l], br0 = r0 >> l, br1 = r1 >> l, bc0 = c0 >> l, bc1 = c1 >> l;
        float v = m[static_cast<size_t>(br0) * nc + bc0];
        v = std::min(v, m[static_cast<size_t>(br0) * nc + bc1]);
        v = std::min(v, m[static_cast<size_t>(br1) * nc + bc0]);
        return std::min(v, m[static_cast<size_t>(br1) * nc + bc1]);
    }

    // The same with columns c0..c1 taken modulo the width (longitude wraps); a span of a whole
    // turn or more is every column.
    float wrapped(int r0, int r1, int64_t c0, int64_t c1) const {
        if (c1 - c0 + 1 >= width) return box(r0, r1, 0, width - 1);
        int64_t a = ((c0 % width) + width) % width, b = a + (c1 - c0);
        if (b < width) return box(r0, r1, static_cast<int>(a), static_cast<int>(b));
        return std::min(box(r0, r1, static_cast<int>(a), width - 1), box(r0, r1, 0, static_cast<int>(b - width)));
    }
};

// What the 2x2 filter answers for every point of the ball (centre c, light at the origin, world
// axes, radius rho; metres, in double), for sure, with the march's float32 arithmetic: 1 (lit:
// the least texel it may read for any direction in the ball's cap is at least the largest limit
// r (1 - FOG_BIAS_REL) - FOG_BIAS_M of its points), 0 (shadowed: the greatest texel is below
// the least limit), or -1 (not known). `slack`: how far (metres) the march's float32 position and
// distance may stray from the exact ones.
inline int ball_state(const MinPyramid& low, const MinPyramid& high, double cx, double cy, double cz, double rho,
                      double slack) {
    const double pi = 3.14159265358979323846, rows = low.rows, scale = rows / pi;
    const double d = std::sqrt(cx * cx + cy * cy + cz * cz);
    rho += slack;
    // The march's limit in float32: r clamped to kMinDistance, (1 - bias_rel) and bias_m as floats.
    const double keep = static_cast<double>(1.0f - FOG_BIAS_REL), bias = static_cast<double>(FOG_BIAS_M);
    const double r_up = std::max(d + rho + slack, static_cast<double>(kMinDistance)) * (1.0 + 1e-6);
    const double limit_up = r_up * keep - bias + 1e-6 * r_up + 1e-7;
    const double r_down = std::max(d - rho - slack, static_cast<double>(kMinDistance)) * (1.0 - 1e-6);
    const double limit_down = r_down * keep - bias - 1e-6 * r_down - 1e-7;
    // The texels the filter may read: rows floor(y) and floor(y) + 1, columns floor(x) and
    // floor(x) + 1 (wrapping), x and y the cap's texel coordinates (direction_texel's, less 0.5)
    // widened by a tenth of a texel for the float32 polynomials' errors (far less).
    const double margin = 0.1;
    int r0 = 0, r1 = low.rows - 1;
    int64_t c0 = 0, c1 = low.width - 1;
    if (d > rho * (1.0 + 1e-9) && d > 1e-12) {  // else the ball holds the light: every direction
        const double beta = std::asin(std::min(rho / d, 1.0));
        const double lat = std::asin(std::max(std::min(cz / d, 1.0), -1.0));
        const double y_lo = (0.5 * pi - std::min(lat + beta, 0.5 * pi)) * scale - 0.5;
        const double y_hi = (0.5 * pi - std::max(lat - beta, -0.5 * pi)) * scale - 0.5;
        r0 = static_cast<int>(std::min(std::max(std::floor(y_lo - margin), 0.0), rows - 1));
        r1 = static_cast<int>(std::min(std::max(std::floor(y_hi + margin) + 1.0, 0.0), rows - 1));
        if (std::fabs(lat) + beta < 0.5 * pi - 1e-9) {  // no pole in the cap: a longitude range
            const double half = std::asin(std::min(std::sin(beta) / std::cos(lat), 1.0));
            const double x = std::atan2(cy, cx) * scale + (rows - 0.5);
            c0 = static_cast<int64_t>(std::floor(x - half * scale - margin));
            c1 = static_cast<int64_t>(std::floor(x + half * scale + margin)) + 1;
        }
    }
    if (static_cast<double>(low.wrapped(r0, r1, c0, c1)) >= limit_up) return 1;
    if (d - rho - slack > 0 && -static_cast<double>(high.wrapped(r0, r1, c0, c1)) < limit_down) return 0;
    return -1;
}

// A block's runs along its rays: [lit0, lit0_end] and [lit1, lit1_end] lit, [dark, dark_end]
// shadowed for sure (lo > hi: none).
struct Runs { float v[6]; };
constexpr int kRunValues = 6;

// Pixels a side of a run block in the 16 x 16 tiles relight makes (a tile of another size is one
// block), and of the blocks walked first, whose runs each of their four blocks starts from;
// blocks a tile.
constexpr int kRunSide = 2, kOuterSide = 2 * kRunSide;
constexpr int kTileBlocks = (16 / kRunSide) * (16 / kRunSide);

// A light with a map but no runs: every block's are these (none), so the same code reads them.
struct NoRuns {
    float v[kTileBlocks * kRunValues];
    NoRuns() { for (int k = 0; k < kTileBlocks * kRunValues; ++k) v[k] = k % 2 ? -3e38f : 3e38f; }
};
const NoRuns kNoRuns;

// Pixels a side of a run block: kRunSide in the 16 x 16 tiles relight makes, else the whole tile.
inline int run_block(int64_t size) {
    return size == 256 ? kRunSide : static_cast<int>(std::lround(std::sqrt(static_cast<double>(size))));
}

// The runs of the rays of one group: directions within `alpha` radians of the unit `axis`, `o`
// the camera minus the light. The group's points between s0 and s1 lie in the ball around
// o + s_m axis of radius (s1 - s0) / 2 + 2 s1 sin(alpha / 2); the walk from 0 to `end` proves
// each piece lit or shadowed, doubling the piece after a proof and halving it after a failure
// down to `shortest`, then steps over what it cannot prove; the two longest lit runs and the
// longest shadowed one are kept (ends rounded inwards to float). `known`: the runs of a group
// that holds this one's rays (or null), true of these rays too, so the walk crosses them at
// once and spends its proofs where that group's walk failed.
inline Runs ray_runs(const MinPyramid& low, const MinPyramid& high, const double* o, const double* axis,
                     double alpha, double end, double piece, double shortest, const Runs* known) {
    const double spread = 2.0 * std::sin(0.5 * alpha), onorm = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
    // Two lit runs and one shadowed, the widest seen from the light: a beam's K samples lie in
    // the piece of the ray inside its cone, so a run's share of them goes with its angle.
    double best[3][2] = {{1, -1}, {1, -1}, {1, -1}}, width[3] = {-1, -1, -1};
    auto angle = [&](double a, double b) {  // between o + a axis and o + b axis, from the light
        const double p[3] = {o[0] + a * axis[0], o[1] + a * axis[1], o[2] + a * axis[2]};
        const double q[3] = {o[0] + b * axis[0], o[1] + b * axis[1], o[2] + b * axis[2]};
        const double cx = p[1] * q[2] - p[2] * q[1], cy = p[2] * q[0] - p[0] * q[2], cz = p[0] * q[1] - p[1] * q[0];
        return std::atan2(std::sqrt(cx * cx + cy * cy + cz * cz), p[0] * q[0] + p[1] * q[1] + p[2] * q[2]);
    };
    auto keep = [&](int state, double a, double b) {
        const double w = angle(a, b);
        if (state == 0) {
            if (w > width[2]) { best[2][0] = a; best[2][1] = b; width[2] = w; }
        } else if (w > width[0]) {
            best[1][0] = best[0][0]; best[1][1] = best[0][1]; width[1] = width[0];
            best[0][0] = a; best[0][1] = b; width[0] = w;
        } else if (w > width[1]) {
            best[1][0] = a; best[1][1] = b; width[1] = w;
        }
    };
    double s = 0, run = 0, step = shortest;
    int state = -1;  // the run being walked: its state and where it began
    while (s < end) {
        if (known != nullptr) {  // inside a run of the enclosing block: its state to the run's end
            int was = -1;
            double until = s;
            for (int q = 0; q < 3; ++q)
                if (known->v[2 * q] <= s && s < known->v[2 * q + 1]) { was = q == 1 ? 0 : 1; until = known->v[2 * q + 1]; }
            if (was >= 0) {
                if (was != state) {
                    if (state >= 0) keep(state, run, s);
                    state = was; run = s;
                }
                s = std::min(until, end);
                piece = step = shortest;  // what follows is where the enclosing block's walk failed
                continue;
            }
        }
        const double s1 = std::min(s + piece, end), mid = 0.5 * (s + s1);
        const double rho = 0.5 * (s1 - s) + s1 * spread;
        // the march's float32 sample position and distance: within some ulps of |o| + s
        const double slack = 2e-6 * (onorm + s1 + 1.0);
        const int got = ball_state(low, high, o[0] + mid * axis[0], o[1] + mid * axis[1], o[2] + mid * axis[2], rho,
                                   slack);
        if (got < 0 && piece > shortest) {
            piece = std::max(0.5 * piece, shortest);
            continue;
        }
        const double next = got < 0 ? std::min(s + step, end) : s1;  // unknown: step over, longer each time
        if (got != state) {
            if (state >= 0) keep(state, run, s);
            state = got; run = s;
        }
        step = got < 0 ? 2.0 * step : shortest;
        if (got >= 0) piece *= 2.0;
        s = next;
    }
    if (state >= 0) keep(state, run, end);
    Runs out;
    for (int k = 0; k < 3; ++k) {
        float lo = static_cast<float>(best[k][0]), hi = static_cast<float>(best[k][1]);
        if (static_cast<double>(lo) < best[k][0]) lo = std::nextafter(lo, 3e38f);  // inwards, never outwards
        if (static_cast<double>(hi) > best[k][1]) hi = std::nextafter(hi, -3e38f);
        if (!(best[k][1] > best[k][0])) { lo = 3e38f; hi = -3e38f; }
        out.v[2 * k] = lo; out.v[2 * k + 1] = hi;
    }
    // stored as lit0, lit0_end, dark, dark_end, lit1, lit1_end
    std::swap(out.v[2], out.v[4]); std::swap(out.v[3], out.v[5]);
    return out;
}

// The runs (tiles, blocks, 6) float of the rays of the listed tiles, per block of run_block(size)
// pixels a side (a tile's pixels row-major; not 256 pixels: one block, the whole tile, which must
// then be square). In a tile of 256, each block of kOuterSide pixels a side is walked first, then
// its four blocks from its runs (a quarter of the cone's width each: the shadows' edges they leave
// unsettled half as wide, for about three times the walk of the outer blocks alone). The other
// tiles' values are not written.
template <typename Texel>
void lit_runs(const Texel* t, int rows, const float* light, const float* camera, int64_t size,
              const int64_t* tile_list, int64_t count, const float* view, const float* t_max, float* out,
              int threads) {
    const MinPyramid low(t, rows, threads, false), high(t, rows, threads, true);
    const bool tiled = size == 256;
    const int side = tiled ? 16 : run_block(size), outer = tiled ? kOuterSide : side, outers = side / outer;
    const int inner = tiled ? kRunSide : side, per_outer = outer / inner, blocks = side / inner;
    const double o[3] = {static_cast<double>(camera[0]) - light[0], static_cast<double>(camera[1]) - light[1],
                         static_cast<double>(camera[2]) - light[2]};
    #pragma omp parallel num_threads(threads)
    {
    std::vector<double> unit(3 * static_cast<size_t>(outer) * outer);  // a block's ray directions
    #pragma omp for schedule(dynamic, 4)
    for (int64_t job = 0; job < count * outers * outers; ++job) {
        const int64_t tile = tile_list[job / (outers * outers)];
        const int cell = static_cast<int>(job % (outers * outers)), oy = cell / outers, ox = cell % outers;
        const float* v = view + tile * size * 3;
        const float* tm = t_max + tile * size;
        // The runs of the rays of pixels [x0, x0 + n) x [y0, y0 + n), from `known` (or null).
        auto walk = [&](int x0, int y0, int n, const Runs* known) {
            double axis[3] = {0, 0, 0}, end = 0;
            double (*dirs)[3] = reinterpret_cast<double (*)[3]>(unit.data());
            int real = 0;
            for (int y = y0; y < y0 + n; ++y)
                for (int x = x0; x < x0 + n; ++x) {
                    const int p = y * side + x;
                    const double vx = v[3 * p], vy = v[3 * p + 1], vz = v[3 * p + 2];
                    const double len = std::sqrt(vx * vx + vy * vy + vz * vz);
                    if (!(len > 0.5) || !(tm[p] > 0)) continue;  // padding: no ray
                    dirs[real][0] = vx / len; dirs[real][1] = vy / len; dirs[real][2] = vz / len;
                    for (int k = 0; k < 3; ++k) axis[k] += dirs[real][k];
                    end = std::max(end, static_cast<double>(tm[p]));
                    ++real;
                }
            Runs runs;
            for (int k = 0; k < kRunValues; ++k) runs.v[k] = k % 2 ? -3e38f : 3e38f;  // none
            if (real == 0) return runs;
            const double alen = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
            for (int k = 0; k < 3; ++k) axis[k] /= alen;
            double cos_min = 1.0;  // the block's cone: the widest ray from its mean axis
            for (int q = 0; q < real; ++q)
                cos_min = std::min(cos_min, dirs[q][0] * axis[0] + dirs[q][1] * axis[1] + dirs[q][2] * axis[2]);
            // and a little more: the march's rays are float32 directions, not exactly unit
            const double alpha = std::acos(std::max(std::min(cos_min, 1.0), -1.0)) + 1e-6;
            return ray_runs(low, high, o, axis, alpha, end * (1 + 1e-6) + 1e-6, 0.25, 0.005, known);
        };
        const Runs first = walk(ox * outer, oy * outer, outer, nullptr);
        for (int q = 0; q < per_outer * per_outer; ++q) {
            const int by = oy * per_outer + q / per_outer, bx = ox * per_outer + q % per_outer;
            const Runs runs = per_outer == 1 ? first : walk(bx * inner, by * inner, inner, &first);
            float* dst = out + (tile * blocks * blocks + by * blocks + bx) * kRunValues;
            for (int k = 0; k < kRunValues; ++k) dst[k] = runs.v[k];
        }
    }
    }
}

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

// What an item's march needs: its beam, fog, gobo and distance map.
template <typename Texel>
struct Item {
    float fx, fy, fz;        // camera minus fixture, beam frame (right, up, forward)
    float ox, oy, oz;        // the same, world axes (the distance map's)
    float h, ramp, tan_h;    // half-angle, 1 / soft width (1e9: hard), tan(h)
    float hg_a, hg_b, hg_num, sigma_t;
    const float* gobo;       // (Sg, Sg, C)
    int gsize, channels;
    const Texel* texels;     // the light's distance map (rows, 2 rows), or null
    int rows;
    const float* bounds;     // its bound table (6, cells, cells, 2) (shadow.py "Bounds")
    int cells;
    const float* runs;       // its ray runs for this item's tile (blocks, 6) (shadow.py "Ray runs")
};

// An array of the per-ray arrays below: a tile's length and 64 bytes more. At 4 KB each, the
// arrays a march reads side by side (a dozen, with the ray runs) started on the same cache sets
// and thrashed the 8-way L1 (measured: the shadowed march 15 % slower); 64 bytes apart, they do not.
constexpr int kRow = kMaxTile + 16;

// The rays of one item that cross the beam, one array per quantity (the vector lanes take
// consecutive rays): interval start and step, b = (camera - fixture) . d, |w|^2 - (t + b)^2,
// the direction on the beam frame's and on world axes, and each step's jitter.
struct Rays {
    float ta[kRow], dt[kRow], b[kRow], perp2[kRow];
    float dx[kRow], dy[kRow], dz[kRow], vx[kRow], vy[kRow], vz[kRow];
    float a0[kRow], a1[kRow], a2[kRow];  // the sums, per channel
    float lit0[kRow], lit0_end[kRow], dark[kRow], dark_end[kRow], lit1[kRow], lit1_end[kRow];
    int pixel[kRow];
    std::vector<float> jitter;  // (steps, kRow)
};

// A shadowed march's arrays, (steps, kRow) like the jitter: how lit each sample is (1, 0; -1
// while not known), then the list of the samples the runs did not settle (k kRow + ray), what the
// bound table says of each, and the list of those left to the filter (entries of the first) with
// the filter's answers; each list with room for its padding.
struct Shadowed {
    std::vector<float> lit, table, filtered;
    std::vector<int> ask, open;
    explicit Shadowed(int steps)
        : lit(static_cast<size_t>(steps) * kRow), table(lit.size() + 8), filtered(lit.size() + 8),
          ask(lit.size() + 8), open(lit.size() + 8) {}
};

// What every sample of an item's march reads: its beam and fog (copied into the march's
// locals, so that the vectoriser knows no store of the sums changes them).
struct Beam {
    float fx, fy, fz, h, ramp, tan_h, hg_a, hg_b, hg_num, sigma_t;
};

// fog.march_fog's weight of the sample at s (metres along the ray): mask * phase *
// exp(-sigma_t (r + s)) / r^2, before gobo and shadow; z (forward), r and 1 / r out.
SR_INLINE float sample_weight(const Beam& c, float s, float b, float perp2, float dz, float& z, float& r,
                           float& inv_r) {
    z = c.fz + s * dz;
    // |w|^2 as (closest approach)^2 + (t + b)^2, as march_fog
    const float r2 = std::max(perp2 + (s + b) * (s + b), kMinDistance * kMinDistance);
    r = std::sqrt(r2);
    inv_r = 1.0f / r;
    const float mask = clampf((c.h - acos_poly(clampf(z * inv_r, -1.0f, 1.0f))) * c.ramp, 0.0f, 1.0f);
    const float cos_phase = clampf(-(b + s) * inv_r, -1.0f, 1.0f);
    const float denom = c.hg_a - c.hg_b * cos_phase;  // 1 + g^2 - 2 g cos
    return mask * c.hg_num * exp_neg(-c.sigma_t * (r + s)) / (r2 * denom * std::sqrt(denom));
}

// The sample's weight w times the gobo at it, added to the ray's sums a0 (a1, a2).
// GOBO: 0 open, 1 a grey gobo (one channel: a third of the fetches), 3 a coloured one.
template <int GOBO>
SR_INLINE void add_sample(float w, float s, float z, float dx, float dy, const Beam& c, const float* __restrict gobo,
                       int gs, int stride, float& a0, float& a1, float& a2) {
    if (GOBO) {  // beam.gobo_uv and beam.sample_gobo (bilinear, edges clamped)
        const float half_zt = 0.5f / (std::max(z, 1e-12f) * c.tan_h);  // one division for u and v
        const float u = clampf(0.5f + (c.fx + s * dx) * half_zt, 0.0f, 1.0f);
        const float v = clampf(0.5f - (c.fy + s * dy) * half_zt, 0.0f, 1.0f);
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
        a0 += w00 * gobo[i00] + w01 * gobo[i01] + w10 * gobo[i10] + w11 * gobo[i11];
        if (GOBO == 3) {
            a1 += w00 * gobo[i00 + 1] + w01 * gobo[i01 + 1] + w10 * gobo[i10 + 1] + w11 * gobo[i11 + 1];
            a2 += w00 * gobo[i00 + 2] + w01 * gobo[i01 + 2] + w10 * gobo[i10 + 2] + w11 * gobo[i11 + 2];
        }
    } else {
        a0 += w;
    }
}

// shadow.shadow_lookup for one sample: 2x2 percentage-closer filtering of the map at the
// direction (wx, wy, wz) (1 / its length inv_r), lit where a texel is at least `limit`.
template <typename Texel>
SR_INLINE float filtered_lit(const Texel* __restrict texels, int rows, float wx, float wy, float wz, float inv_r,
                          float limit) {
    const int width = 2 * rows;
    const float frows = static_cast<float>(rows), map_scale = frows / kPi;
    const float x = atan2_poly(wy, wx) * map_scale + (frows - 0.5f);
    const float y = acos_poly(clampf(wz * inv_r, -1.0f, 1.0f)) * map_scale - 0.5f;
    const float x0 = std::floor(x), y0 = std::floor(y);
    const float ex = x - x0, ey = y - y0;
    int c0 = static_cast<int>(x0);  // in [-1, W]: longitude wraps
    c0 = c0 < 0 ? c0 + width : (c0 >= width ? c0 - width : c0);
    const int c1 = c0 + 1 == width ? 0 : c0 + 1;
    const int r0 = std::min(std::max(static_cast<int>(y0), 0), rows - 1);
    const int r1 = std::min(std::max(static_cast<int>(y0) + 1, 0), rows - 1);
    const float s00 = texel(texels, r0 * width + c0) >= limit ? 1.0f : 0.0f;
    const float s01 = texel(texels, r0 * width + c1) >= limit ? 1.0f : 0.0f;
    const float s10 = texel(texels, r1 * width + c0) >= limit ? 1.0f : 0.0f;
    const float s11 = texel(texels, r1 * width + c1) >= limit ? 1.0f : 0.0f;
    const float top = s00 + (s01 - s00) * ex, bottom = s10 + (s11 - s10) * ex;
    return top + (bottom - top) * ey;
}

// fog.march_fog for the item's `count` rays: the steps one after the other, the rays side by side
// in the vector lanes; the sums times the step into rays.a*. A light with a map (MAPPED) weighs
// each sample by how lit it is, lit (steps, kRow): times 1.0 (exact) where it is lit, so a map
// that hits nothing gives march_rays' sums bit for bit.
template <int GOBO, bool MAPPED, typename Texel>
void march_rays(const Item<Texel>& it, Rays& rays, int count, int steps, const float* __restrict lit) {
    const Beam c{it.fx, it.fy, it.fz, it.h, it.ramp, it.tan_h, it.hg_a, it.hg_b, it.hg_num, it.sigma_t};
    const float* __restrict gobo = it.gobo;
    const int gs = it.gsize, stride = GOBO == 1 ? 1 : it.channels;
    const float* __restrict ta_ = rays.ta; const float* __restrict dt_ = rays.dt;
    const float* __restrict b_ = rays.b; const float* __restrict perp2_ = rays.perp2;
    const float* __restrict dx_ = rays.dx; const float* __restrict dy_ = rays.dy;
    const float* __restrict dz_ = rays.dz;
    float* __restrict o0 = rays.a0; float* __restrict o1 = rays.a1; float* __restrict o2 = rays.a2;
    for (int i = 0; i < count; ++i) { o0[i] = 0.0f; o1[i] = 0.0f; o2[i] = 0.0f; }
    for (int k = 0; k < steps; ++k) {
        const float* __restrict jk = rays.jitter.data() + k * kRow;
        const float* __restrict lk = MAPPED ? lit + k * kRow : nullptr;
        #pragma omp simd
        for (int i = 0; i < count; ++i) {
            const float s = ta_[i] + (static_cast<float>(k) + jk[i]) * dt_[i];
            float z, r, inv_r;
            const float w = sample_weight(c, s, b_[i], perp2_[i], dz_[i], z, r, inv_r);
            add_sample<GOBO>(MAPPED ? w * lk[i] : w, s, z, dx_[i], dy_[i], c, gobo, gs, stride, o0[i], o1[i], o2[i]);
        }
    }
    for (int i = 0; i < count; ++i) {  // the sums times the step (march_fog's length / steps)
        o0[i] *= dt_[i];
        o1[i] = GOBO == 3 ? o1[i] * dt_[i] : o0[i];  // open and grey: one channel, three times
        o2[i] = GOBO == 3 ? o2[i] * dt_[i] : o0[i];
    }
}

// How lit each sample of a light with a map is, before its march (march_rays<..., true>): (1) for
// every sample, 1 or 0 where its ray block's runs settle it (shadow.py "Ray runs": made once per
// fixture position, they say for most samples that the filter would answer exactly 1 or 0, with a
// few compares); (2) for the others, gathered into one list of all steps, the bound-table cell
// (shadow.py "Bounds": one division), which settles most of them as exactly 1 or 0; (3) the filter
// (an atan2, an acos and four texels) for the samples neither could settle, gathered into a
// shorter list. Each sample's answer is the filter's wherever it was settled (the runs and the
// table claim only what the filter would give), so they change no bit of the march.
constexpr int kVector = 8;  // float lanes of a 256-bit vector

// The indices base + i of the negative values among values[0, count), appended to list at n, in
// order; returns the new length.
SR_INLINE int append_negative(const float* __restrict values, int count, int base, int* __restrict list, int n) {
#if defined(__AVX__)
    for (int g = 0; g < count; g += kVector) {  // the sign bits of a vector at once
        unsigned m = static_cast<unsigned>(_mm256_movemask_ps(_mm256_loadu_ps(values + g)));
        if (count - g < kVector) m &= (1u << (count - g)) - 1u;
        for (; m; m &= m - 1) list[n++] = base + g + __builtin_ctz(m);
    }
#else
    for (int i = 0; i < count; ++i) {  // branch-free
        list[n] = base + i;
        n += values[i] < 0 ? 1 : 0;
    }
#endif
    return n;
}

// A list of n entries padded to whole vectors with its last one repeated (the padding's results are
// computed twice, the same, and not read). Whole vectors: a sample is settled or filtered by the
// same instructions wherever it falls in the list (a loop's scalar tail divides exactly, its vector
// body by a reciprocal), so the lists change no bit of the result.
SR_INLINE int pad_list(int* __restrict list, int n) {
    const int padded = (n + kVector - 1) / kVector * kVector;
    for (int q = n; q < padded; ++q) list[q] = list[n - 1];
    return padded;
}

template <typename Texel>
void shadow_factors(const Item<Texel>& it, const Rays& rays, Shadowed& sh, int count, int steps) {
    const float ox = it.ox, oy = it.oy, oz = it.oz;
    const Texel* __restrict texels = it.texels;
    const float* __restrict bounds = it.bounds;
    const int rows = it.rows, cells = it.cells;
    const float* __restrict ta_ = rays.ta; const float* __restrict dt_ = rays.dt;
    const float* __restrict b_ = rays.b; const float* __restrict perp2_ = rays.perp2;
    const float* __restrict vx_ = rays.vx; const float* __restrict vy_ = rays.vy; const float* __restrict vz_ = rays.vz;
    const float* __restrict jt_ = rays.jitter.data();
    const float* __restrict l0_ = rays.lit0; const float* __restrict l0e_ = rays.lit0_end;
    const float* __restrict l1_ = rays.lit1; const float* __restrict l1e_ = rays.lit1_end;
    const float* __restrict d_ = rays.dark; const float* __restrict de_ = rays.dark_end;
    float* __restrict lit_ = sh.lit.data();
    float* __restrict t_ = sh.table.data(); float* __restrict f_ = sh.filtered.data();
    int* __restrict ask_ = sh.ask.data(); int* __restrict open_ = sh.open.data();
    // (1) the runs, a ray's six values read once for its steps
    #pragma omp simd
    for (int i = 0; i < count; ++i) {
        const float l0 = l0_[i], l0e = l0e_[i], l1 = l1_[i], l1e = l1e_[i], d = d_[i], de = de_[i];
        const float ta = ta_[i], dt = dt_[i];
        for (int k = 0; k < steps; ++k) {
            const float s = ta + (static_cast<float>(k) + jt_[k * kRow + i]) * dt;  // march_rays' sample
            // bitwise, not short-circuit: a branch in the loop would keep it scalar
            const bool lit = ((s >= l0) & (s <= l0e)) | ((s >= l1) & (s <= l1e));
            const bool dark = (s >= d) & (s <= de);
            lit_[k * kRow + i] = lit ? 1.0f : (dark ? 0.0f : -1.0f);
        }
    }
    int asked = 0;  // entries k kRow + i
    for (int k = 0; k < steps; ++k) asked = append_negative(lit_ + k * kRow, count, k * kRow, ask_, asked);
    if (asked == 0) return;
    const int asked_padded = pad_list(ask_, asked);
    // A listed sample: its distance along the ray, direction from the light and the bias's limit.
    auto where = [&](int e, float& wx, float& wy, float& wz, float& r, float& limit) SR_INLINE_LAMBDA {
        const int k = e / kRow, i = e - k * kRow;
        const float s = ta_[i] + (static_cast<float>(k) + jt_[e]) * dt_[i];
        r = std::sqrt(std::max(perp2_[i] + (s + b_[i]) * (s + b_[i]), kMinDistance * kMinDistance));
        limit = r * (1.0f - FOG_BIAS_REL) - FOG_BIAS_M;
        wx = ox + s * vx_[i]; wy = oy + s * vy_[i]; wz = oz + s * vz_[i];
    };
    // (2) the bound table: 1, 0, or -1 (the filter decides)
    for (int g = 0; g < asked_padded; g += kVector) {
        #pragma omp simd
        for (int j = g; j < g + kVector; ++j) {
            float wx, wy, wz, r, limit;
            where(ask_[j], wx, wy, wz, r, limit);
            const int cell = cube_cell(wx, wy, wz, cells);
            const float lo = bounds[2 * cell], hi = bounds[2 * cell + 1];
            const bool seen = std::max(std::max(std::fabs(wx), std::fabs(wy)), std::fabs(wz)) > 0;
            t_[j] = !seen ? -1.0f : (limit <= lo ? 1.0f : (limit > hi ? 0.0f : -1.0f));
        }
    }
    // (3) the filter, for the entries of the list the table left
    const int listed = append_negative(t_, asked, 0, open_, 0);
    const int listed_padded = listed ? pad_list(open_, listed) : 0;
    for (int g = 0; g < listed_padded; g += kVector) {
        #pragma omp simd
        for (int m = g; m < g + kVector; ++m) {
            float wx, wy, wz, r, limit;
            where(ask_[open_[m]], wx, wy, wz, r, limit);
            f_[m] = filtered_lit(texels, rows, wx, wy, wz, 1.0f / r, limit);
        }
    }
    for (int m = 0; m < listed; ++m) t_[open_[m]] = f_[m];
    for (int j = 0; j < asked; ++j) lit_[ask_[j]] = t_[j];
}

}  // namespace

// Fog of items (look, light, tile), sorted by (look, tile), added into o (N * Nt, S, 3) at
// (look * tiles + tile): times rgb, candela and sigma_s. The items of one (look, tile) go to
// one thread, one after the other, so no two threads write a pixel and the sum's order is fixed.
template <typename Texel>
void fog_items_raw(
    int64_t items, int64_t size, int64_t kmax, int64_t gsize, int64_t channels, int64_t lights, int64_t steps,
    int64_t tiles, const int64_t* __restrict lk, const int64_t* __restrict li, const int64_t* __restrict ti,
    const float* __restrict vd, const float* __restrict tm, const float* __restrict jt,
    const float* __restrict cam, const float* __restrict lp, const float* __restrict pi,
    const float* __restrict fr, const float* __restrict hf, const float* __restrict ch, const float* __restrict th,
    const float* __restrict isw, const float* __restrict col, const int64_t* __restrict gb,
    const float* __restrict gi, const float* __restrict st, const float* __restrict ss, const float* __restrict an,
    const Texel* __restrict texels, const int64_t* __restrict map_offset, const int64_t* __restrict map_rows,
    const float* __restrict bounds, const int64_t* __restrict bound_offset, const float* __restrict runs,
    const int64_t* __restrict runs_offset, float* __restrict o, int threads) {
    std::vector<int64_t> group{0};  // where each run of items of one (look, tile) starts
    for (int64_t a = 1; a < items; ++a)
        if (lk[a] != lk[a - 1] || ti[a] != ti[a - 1]) group.push_back(a);
    group.push_back(items);
    const int64_t groups = static_cast<int64_t>(group.size()) - 1;
    // torch's thread count, passed in: the extension's OpenMP pool is not torch's own.
    #pragma omp parallel num_threads(threads)
    {
    Rays rays;
    Shadowed shadowed(static_cast<int>(steps));
    rays.jitter.assign(static_cast<size_t>(steps) * kRow, 0.0f);
    float ta_all[kMaxTile], tb_all[kMaxTile];
    #pragma omp for schedule(dynamic, 4)
    for (int64_t g = 0; g < groups; ++g) {
      for (int64_t a = group[g]; a < group[g + 1]; ++a) {
        const int64_t n = lk[a], l = li[a], t = ti[a], nl = n * lights + l;
        const float* R = fr + nl * 9;  // rows right, up, forward
        Item<Texel> it;
        it.ox = cam[0] - lp[3 * l]; it.oy = cam[1] - lp[3 * l + 1]; it.oz = cam[2] - lp[3 * l + 2];
        const float ox = it.ox, oy = it.oy, oz = it.oz;
        const float c0 = ox * ox + oy * oy + oz * oz;
        it.fx = R[0] * ox + R[1] * oy + R[2] * oz;
        it.fy = R[3] * ox + R[4] * oy + R[5] * oz;
        it.fz = R[6] * ox + R[7] * oy + R[8] * oz;
        it.h = hf[nl]; it.tan_h = th[nl];
        it.ramp = isw[nl] > 0 ? isw[nl] : 1e9f;  // a hard edge as a very steep ramp, as march_fog
        const float g_hg = an[n];
        it.hg_a = 1.0f + g_hg * g_hg; it.hg_b = 2.0f * g_hg; it.hg_num = (1.0f - g_hg * g_hg) / (4.0f * kPi);
        it.sigma_t = st[n];
        const int64_t gob = gb[nl];
        it.gobo = gi + gob * gsize * gsize * channels;
        it.gsize = static_cast<int>(gsize); it.channels = static_cast<int>(channels);
        it.rows = texels != nullptr ? static_cast<int>(map_rows[l]) : 0;
        it.texels = it.rows > 0 ? texels + map_offset[l] : nullptr;
        it.bounds = it.rows > 0 ? bounds + bound_offset[l] : nullptr;
        it.cells = 2 * std::max(1, it.rows / BOUND_CELL_ROWS);  // shadow.bound_cells
        // its ray runs: kTileBlocks blocks a tile of 256 (lit_runs), else one; none: the sentinel
        it.runs = it.rows > 0 && runs != nullptr && runs_offset[l] >= 0
                  ? runs + runs_offset[l] + t * (size == 256 ? kTileBlocks : 1) * kRunValues : kNoRuns.v;
        const float cos_h = ch[nl];
        // Pass 1: the cone interval of every ray of the tile, side by side in the vector lanes.
        const int64_t first = t * size;
        const float* __restrict v0 = vd + 3 * first;
        const float* __restrict tm0 = tm + first;
        #pragma omp simd
        for (int64_t p = 0; p < size; ++p) {
            const float vx = v0[3 * p], vy = v0[3 * p + 1], vz = v0[3 * p + 2];
            const float b = vx * ox + vy * oy + vz * oz;
            const float dz = R[6] * vx + R[7] * vy + R[8] * vz;
            float ta, tb;
            cone_interval(cos_h, it.fz, dz, c0, b, tm0[p], ta, tb);
            ta_all[p] = ta;
            tb_all[p] = tb;
        }
        // Gather the rays that cross the beam (relight's tb > ta) into the lanes' arrays.
        int count = 0;
        for (int64_t p = 0; p < size; ++p) {
            const float ta = ta_all[p], tb = tb_all[p];
            if (!(tb > ta)) continue;
            const float vx = v0[3 * p], vy = v0[3 * p + 1], vz = v0[3 * p + 2];
            const float b = vx * ox + vy * oy + vz * oz;
            const float dx = R[0] * vx + R[1] * vy + R[2] * vz;
            const float dy = R[3] * vx + R[4] * vy + R[5] * vz;
            const float dz = R[6] * vx + R[7] * vy + R[8] * vz;
            const float px = it.fx - b * dx, py = it.fy - b * dy, pz = it.fz - b * dz;
            rays.ta[count] = ta; rays.dt[count] = (tb - ta) / static_cast<float>(steps);
            rays.b[count] = b; rays.perp2[count] = px * px + py * py + pz * pz;
            rays.dx[count] = dx; rays.dy[count] = dy; rays.dz[count] = dz;
            rays.vx[count] = vx; rays.vy[count] = vy; rays.vz[count] = vz;
            const float* jk = jt + (first + p) * kmax;
            for (int64_t k = 0; k < steps; ++k) rays.jitter[k * kRow + count] = jk[k];
            if (it.rows > 0) {  // a light with a map: its ray runs (none where there are none)
                const float* q = it.runs + (size == 256 ? ((p >> 4) / kRunSide) * (16 / kRunSide) + (p & 15) / kRunSide : 0) * kRunValues;
                rays.lit0[count] = q[0]; rays.lit0_end[count] = q[1]; rays.dark[count] = q[2];
                rays.dark_end[count] = q[3]; rays.lit1[count] = q[4]; rays.lit1_end[count] = q[5];
            }
            rays.pixel[count++] = static_cast<int>(p);
        }
        if (count == 0) continue;
        // Pass 2: the march. Open beams skip the gobo, lights without a map the lookup.
        const int k = static_cast<int>(steps);
        const bool grey = it.channels == 1, mapped = it.rows > 0;
        const float* lit = nullptr;
        if (mapped) {
            shadow_factors(it, rays, shadowed, count, k);
            lit = shadowed.lit.data();
        }
        if (gob == 0) mapped ? march_rays<0, true>(it, rays, count, k, lit) : march_rays<0, false>(it, rays, count, k, lit);
        else if (grey) mapped ? march_rays<1, true>(it, rays, count, k, lit) : march_rays<1, false>(it, rays, count, k, lit);
        else mapped ? march_rays<3, true>(it, rays, count, k, lit) : march_rays<3, false>(it, rays, count, k, lit);
        const float scale_l = pi[l] * ss[n];
        const float sr = col[3 * nl] * scale_l, sg = col[3 * nl + 1] * scale_l, sb = col[3 * nl + 2] * scale_l;
        float* dst = o + (n * tiles + t) * size * 3;
        for (int i = 0; i < count; ++i) {
            float* d = dst + 3 * rays.pixel[i];
            d[0] += rays.a0[i] * sr;
            d[1] += rays.a1[i] * sg;
            d[2] += rays.a2[i] * sb;
        }
      }
    }
    }
}

"""

_BINDING = r"""
// The C entry point, on raw addresses (torch tensors' data_ptr(), checked by fused_fog_add).
// No torch or pybind11 headers: a fresh machine builds this in seconds, not minutes; called
// through ctypes, which releases the GIL while it runs (the render's writer threads go on).
extern "C" void showrender_fog(
    int64_t items, int64_t size, int64_t kmax, int64_t gsize, int64_t channels, int64_t lights, int64_t steps,
    int64_t tiles, const int64_t* lk, const int64_t* li, const int64_t* ti, const float* vd, const float* tm,
    const float* jt, const float* cam, const float* lp, const float* pi, const float* fr, const float* hf,
    const float* ch, const float* th, const float* isw, const float* col, const int64_t* gb, const float* gi,
    const float* st, const float* ss, const float* an, const void* texels, int half_maps,
    const int64_t* map_offset, const int64_t* map_rows, const float* bounds, const int64_t* bound_offset,
    const float* runs, const int64_t* runs_offset, float* o, int threads) {
    if (half_maps)
        fog_items_raw(items, size, kmax, gsize, channels, lights, steps, tiles, lk, li, ti, vd, tm, jt, cam, lp, pi,
                      fr, hf, ch, th, isw, col, gb, gi, st, ss, an, static_cast<const uint16_t*>(texels),
                      map_offset, map_rows, bounds, bound_offset, runs, runs_offset, o, threads);
    else
        fog_items_raw(items, size, kmax, gsize, channels, lights, steps, tiles, lk, li, ti, vd, tm, jt, cam, lp, pi,
                      fr, hf, ch, th, isw, col, gb, gi, st, ss, an, static_cast<const float*>(texels),
                      map_offset, map_rows, bounds, bound_offset, runs, runs_offset, o, threads);
}

// The ray runs (tiles, blocks, 6) float of the listed tiles' rays for the light at `light` with the
// map of `rows` rows at `texels` (shadow.py "Ray runs"); the other tiles' values are not written.
extern "C" void showrender_fog_runs(const void* texels, int half_map, int64_t rows, const float* light,
                                    const float* camera, int64_t size, const int64_t* tile_list, int64_t count,
                                    const float* view, const float* t_max, float* out, int threads) {
    if (half_map)
        lit_runs(static_cast<const uint16_t*>(texels), static_cast<int>(rows), light, camera, size, tile_list,
                 count, view, t_max, out, threads);
    else
        lit_runs(static_cast<const float*>(texels), static_cast<int>(rows), light, camera, size, tile_list,
                 count, view, t_max, out, threads);
}

// The bound table (6, n, n, 2) float of the map of `rows` rows at `texels` (shadow.py "Bounds").
extern "C" void showrender_fog_bounds(const void* texels, int half_map, int64_t rows, int64_t n, float* out,
                                      int threads) {
    if (half_map)
        bound_table(static_cast<const uint16_t*>(texels), static_cast<int>(rows), static_cast<int>(n), out, threads);
    else
        bound_table(static_cast<const float*>(texels), static_cast<int>(rows), static_cast<int>(n), out, threads);
}
"""

# showrender_fog's arguments in order: sizes and flags as C integers, arrays as addresses.
_I64, _PTR, _INT = ctypes.c_int64, ctypes.c_void_p, ctypes.c_int
_ARGTYPES = [_I64] * 8 + [_PTR] * 21 + [_INT] + [_PTR] * 7 + [_INT]
_RUNS_ARGTYPES = [_PTR, _INT, _I64, _PTR, _PTR, _I64, _PTR, _I64, _PTR, _PTR, _PTR, _INT]
_BOUND_ARGTYPES = [_PTR, _INT, _I64, _I64, _PTR, _INT]
_MODULE = None
_BOUNDS_ENTRY = None
_RUNS_ENTRY = None
_PROBLEM: str | None = None
# The bound tables made so far, by the map buffer they were made from (id of scene.shadow_texels).
_TABLES: dict[int, dict] = {}
# The ray runs made so far, by the camera rays they were made for (id of the fog scene's view_dirs).
_RUNS: dict[int, dict] = {}
RUN_VALUES = 6  # per block: lit, lit end, shadowed, shadowed end, lit, lit end (shadow.py "Ray runs")
RUN_SIDE = 2  # pixels a side of a run block in relight's 16 x 16 tiles (the kernel's kRunSide)


def run_blocks(size: int) -> int:
    """Run blocks per tile of ``size`` pixels: 64 blocks of 2 x 2 in relight's 16 x 16 tiles, else one."""
    return (16 // RUN_SIDE) ** 2 if size == 256 else 1


def _source(text: str) -> str:
    """The kernel's C++ with the shadow lookup's bias constants written in (kernel/shadow.py's)."""
    return text.replace("FOG_BIAS_REL", f"{FOG_BIAS_REL!r}f").replace("FOG_BIAS_M", f"{FOG_BIAS_M!r}f") \
        .replace("BOUND_CELL_ROWS", str(BOUND_CELL_ROWS))


def _build():
    """The compiled entry point, built on first use (once per machine, some seconds)."""
    global _MODULE, _BOUNDS_ENTRY, _RUNS_ENTRY, _PROBLEM
    if _MODULE is None and _PROBLEM is None:
        flags = ["-O3", "-fopenmp", "-march=native", "-ffast-math"]
        if platform.machine().lower() in ("x86_64", "amd64"):
            # 256-bit vectors where the CPU has them: gcc's tuning for Zen 1 picks
            # 128-bit ones, which measured 12 % slower here (two 128-bit halves per
            # instruction, but half the loop overhead and more work in flight).
            flags.append("-mprefer-vector-width=256")
        # -march=native: a build cache shared by machines with other CPUs (a farm's home
        # directory) keeps one build per kind of CPU and version of the sources (build_name)
        sources = [_source(_KERNEL), _BINDING]
        _MODULE, _PROBLEM = load_entry("showrender_fused_fog", sources, flags, ["-fopenmp", "-lm"],
                                       "showrender_fog", _ARGTYPES)
        if _MODULE is not None:  # the same library (torch's cache has it now): its second entry point
            _BOUNDS_ENTRY, _PROBLEM = load_entry("showrender_fused_fog", sources, flags, ["-fopenmp", "-lm"],
                                                 "showrender_fog_bounds", _BOUND_ARGTYPES)
            if _BOUNDS_ENTRY is not None:
                _RUNS_ENTRY, _PROBLEM = load_entry("showrender_fused_fog", sources, flags, ["-fopenmp", "-lm"],
                                                   "showrender_fog_runs", _RUNS_ARGTYPES)
            if _BOUNDS_ENTRY is None or _RUNS_ENTRY is None:
                _MODULE = None
    return _MODULE


def fused_fog_problem() -> str | None:
    """None when the fused fog kernel is built (building it if needed), else why not, in one line."""
    if os.environ.get("SHOWRENDER_NO_FUSED_FOG"):
        return "SHOWRENDER_NO_FUSED_FOG is set"
    _build()
    return _PROBLEM


def _kernel_map(distances: torch.Tensor) -> torch.Tensor:
    """A distance map (H, 2 H) float16/float32 as the kernel's entry points read it: contiguous,
    its halves 4-byte aligned; builds the kernel (RuntimeError where it cannot be built)."""
    if _build() is None:
        raise RuntimeError(f"the fused fog kernel is not available: {_PROBLEM}")
    height, width = distances.shape
    if width != 2 * height or distances.dtype not in (torch.float16, torch.float32):
        raise ValueError(f"a (H, 2 H) float16 or float32 map expected, found {distances.dtype} {tuple(distances.shape)}")
    distances = distances.detach().contiguous()
    if distances.data_ptr() % 4:  # halves are read in aligned pairs
        distances = distances.clone()
    return distances


def shadow_bounds(distances: torch.Tensor) -> torch.Tensor:
    """(6, N, N, 2) float32 bound table of one distance map (H, 2 H) float16 or float32 (shadow.py
    "Bounds", N = ``shadow.bound_cells(H)``): per ``shadow.cube_cell``, the minimum and maximum of
    every texel ``shadow_lookup``'s filter may read for a direction in it. Some milliseconds."""
    distances = _kernel_map(distances)
    height = distances.shape[0]
    cells = bound_cells(height)
    table = torch.empty((6, cells, cells, 2), dtype=torch.float32)
    _BOUNDS_ENTRY(distances.data_ptr(), distances.dtype == torch.float16, height, cells, table.data_ptr(),
                  torch.get_num_threads())
    return table


def bound_tables(source: torch.Tensor, texels: torch.Tensor, offset: torch.Tensor,
                 rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(bounds, bound_offset): the bound tables of the maps that lights (``rows`` > 0) use, float32
    one after the other, and where each light's starts (L,) long.

    Made from ``texels`` (the kernel's copy of ``source``, a scene's ``shadow_texels``) on the
    first call for a map and kept while ``source`` lives (and is not written to in place), so a
    venue's tables are made once, by its first frame with fog.
    """
    try:
        version = source._version
    except RuntimeError:  # an inference tensor: it cannot be written in place outside inference mode
        version = None
    entry = _TABLES.get(id(source))
    if entry is None or entry["ref"]() is not source or entry["version"] != version:
        key = id(source)
        entry = {"ref": weakref.ref(source, lambda _, key=key: _TABLES.pop(key, None)), "version": version,
                 "maps": {}, "joined": {}}
        _TABLES[key] = entry
    used = tuple(sorted({(int(o), int(h)) for o, h in zip(offset.tolist(), rows.tolist()) if h > 0}))
    if used not in entry["joined"]:
        for o, h in used:
            if (o, h) not in entry["maps"]:
                entry["maps"][(o, h)] = shadow_bounds(texels[o: o + 2 * h * h].view(h, 2 * h)).reshape(-1)
        starts = {}
        start = 0
        for o, h in used:
            starts[(o, h)], start = start, start + entry["maps"][(o, h)].numel()
        entry["joined"][used] = (torch.cat([entry["maps"][k] for k in used]), starts)
    bounds, starts = entry["joined"][used]
    bound_offset = torch.tensor([starts.get((int(o), int(h)), 0) for o, h in zip(offset.tolist(), rows.tolist())],
                                dtype=torch.long)
    return bounds, bound_offset


def ray_runs(distances: torch.Tensor, light: torch.Tensor, camera: torch.Tensor, view: torch.Tensor,
             t_max: torch.Tensor, tiles: torch.Tensor | None = None) -> torch.Tensor:
    """(Nt, B, 6) float32 ray runs of one light with a map (shadow.py "Ray runs"), B = ``run_blocks(S)``:
    per block of rays, two runs of the ray parameter ``s`` (metres from the camera) where every point
    ``camera + s * view`` of every ray of the block is exactly lit by ``shadow_lookup`` (the 2x2
    filter gives 1.0, with the march's float32 arithmetic) and one where every one is exactly
    shadowed (0.0), as (lit, lit end, shadowed, shadowed end, lit, lit end); none: 3e38, -3e38.

    Args: distances (H, 2 H) float16/float32 map around ``light`` (3,) world metres; camera (3,);
    view (Nt, S, 3) unit ray directions, tile order (a tile's pixels row-major; S = 256 or a
    square); t_max (Nt, S) ray lengths, metres (0: no ray); tiles: the tiles to do (long), default
    all (the others are left with no runs).
    """
    distances = _kernel_map(distances)
    height = distances.shape[0]
    view = view.detach().float().contiguous()
    t_max = t_max.detach().float().contiguous()
    count, size = t_max.shape
    if view.shape != (count, size, 3) or size > 1024 or (size != 256 and round(size ** 0.5) ** 2 != size):
        raise ValueError(f"rays (Nt, S, 3) and lengths (Nt, S) of square tiles expected, "
                         f"found {tuple(view.shape)} {tuple(t_max.shape)}")
    tiles = torch.arange(count) if tiles is None else tiles.detach().long().contiguous()
    if tiles.numel() and (int(tiles.min()) < 0 or int(tiles.max()) >= count):
        raise ValueError("a tile outside the rays")
    light = light.detach().float().contiguous()
    camera = camera.detach().float().contiguous()
    out = torch.empty((count, run_blocks(size), RUN_VALUES))
    out[..., 0::2], out[..., 1::2] = 3e38, -3e38
    _RUNS_ENTRY(distances.data_ptr(), distances.dtype == torch.float16, height, light.data_ptr(), camera.data_ptr(),
                size, tiles.data_ptr(), tiles.numel(), view.data_ptr(), t_max.data_ptr(), out.data_ptr(),
                torch.get_num_threads())
    return out


def scene_runs(scene, texels: torch.Tensor, offset: torch.Tensor, rows: torch.Tensor,
               lights: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(runs, runs_offset): the ray runs (``ray_runs``) of the scene's fog rays for its first
    ``lights`` lights with a map, one after the other, flat, and where each light's start (L,)
    long, -1 for a light without.

    Made on the first call for a fixture position (the light's position and map) and camera rays
    (the fog scene's ``view_dirs``, ``t_max`` and ``camera_pos``), and kept while those rays
    live: a fixture's pan, tilt, zoom, gobo and the fog change nothing in them, so a venue's
    runs are made once, by the first frame with fog.
    """
    view = scene.view_dirs
    entry = _RUNS.get(id(view))
    if entry is None or entry["ref"]() is not view or entry["t_max"]() is not scene.t_max:
        key = id(view)
        entry = {"ref": weakref.ref(view, lambda _, key=key: _RUNS.pop(key, None)),
                 "t_max": weakref.ref(scene.t_max), "rays": {}, "joined": {}}
        _RUNS[key] = entry
    camera = tuple(float(x) for x in scene.camera_pos.tolist())
    source = scene.shadow_texels
    version = None if source.is_inference() else source._version
    keys = []
    for l in range(lights):
        o, h = int(offset[l]), int(rows[l])
        if h <= 0:
            keys.append(None)
            continue
        key = (id(source), version, o, h, tuple(float(x) for x in scene.light_pos[l].tolist()), camera)
        if key not in entry["rays"]:
            entry["rays"][key] = ray_runs(texels[o: o + 2 * h * h].view(h, 2 * h), scene.light_pos[l],
                                          scene.camera_pos, view, scene.t_max).reshape(-1)
        keys.append(key)
    used = tuple(dict.fromkeys(k for k in keys if k is not None))
    if used not in entry["joined"]:
        starts, start = {}, 0
        for k in used:
            starts[k], start = start, start + entry["rays"][k].numel()
        joined = entry["rays"][used[0]] if len(used) == 1 else torch.cat([entry["rays"][k] for k in used])
        entry["joined"][used] = (joined, starts)
    runs, starts = entry["joined"][used]
    runs_offset = torch.tensor([starts[k] if k is not None else -1 for k in keys], dtype=torch.long)
    return runs, runs_offset


def fused_fog_add(scene, flat: dict, fog, items: torch.Tensor, lights: int, steps: int, out: torch.Tensor) -> None:
    """Add the fog of ``items`` (A, 3) long (look, light, tile) into ``out`` (N * Nt, S, 3), tile
    order, as ``relight._shade_fog`` and an ``index_add_`` would (CPU, float32).

    The kernel sorts nothing itself: items are put in (look, tile) order here, so that one
    thread adds all the lights of a tile, in light order (the same sum whatever the thread
    count). Lights with a distance map (``scene.shadow_rows`` > 0) fetch it, float16 maps as
    stored (the kernel widens each texel it reads, as the torch code compares in float32).
    """
    module = _build()
    if module is None:
        raise RuntimeError(f"the fused fog kernel is not available: {_PROBLEM}")
    if items.shape[0] == 0:
        return
    tiles, size = scene.hit.shape
    items = items[torch.argsort(items[:, 0] * tiles + items[:, 2], stable=True)]
    f32 = lambda x: x.detach().contiguous().float()  # noqa: E731 - no copy for what is already so
    long = lambda x: x.detach().contiguous().long()  # noqa: E731
    lights_all = scene.light_pos.shape[0]
    texels = getattr(scene, "shadow_texels", None)
    bounds, bound_offset = None, torch.zeros(lights_all, dtype=torch.long)
    runs, runs_offset = None, torch.full((lights_all,), -1, dtype=torch.long)
    if texels is None:
        texels = torch.zeros(0)
        offset = rows = torch.zeros(lights_all, dtype=torch.long)
    else:
        offset, rows = long(scene.shadow_offset), long(scene.shadow_rows)
        texels = texels.detach()
        if texels.dtype not in (torch.float16, torch.float32):
            texels = texels.float()
        texels = texels.contiguous()
        if texels.data_ptr() % 4:  # a view at an odd half: the kernel reads halves in aligned pairs
            texels = texels.clone()
    # Every tensor the kernel reads, kept alive (and contiguous) for the call.
    k = dict(
        look=long(items[:, 0]), light=long(items[:, 1]), tile=long(items[:, 2]), view=f32(scene.view_dirs),
        t_max=f32(scene.t_max), jitter=f32(scene.jitter), camera=f32(scene.camera_pos),
        light_pos=f32(scene.light_pos), intensity=f32(scene.pass_intensity), frame=f32(flat["frame"]),
        half=f32(flat["half"]), cos=f32(flat["cos"]), tan=f32(flat["tan"]), isw=f32(flat["isw"]),
        rgb=f32(flat["rgb"]), gobo=long(flat["gobo"]), gobos=f32(scene.gobos), sigma_t=f32(fog.sigma_t),
        sigma_s=f32(fog.sigma_s), anisotropy=f32(fog.anisotropy), offset=offset, rows=rows,
    )
    # What the kernel trusts (it reads raw addresses): shapes, index ranges, map extents.
    looks = k["sigma_t"].shape[0]
    if size > 1024 or k["view"].shape != (tiles, size, 3) or k["t_max"].shape != (tiles, size) \
            or k["jitter"].shape[:2] != (tiles, size) or k["jitter"].shape[2] < steps:
        raise ValueError(f"tiles of at most 1024 pixels with rays, lengths and {steps} jitters expected")
    if not (out.is_contiguous() and out.dtype == torch.float32 and out.shape == (looks * tiles, size, 3)):
        raise ValueError(f"out must be a contiguous float32 ({looks * tiles}, {size}, 3), "
                         f"found {out.dtype} {tuple(out.shape)}")
    if k["frame"].shape != (looks * lights, 3, 3) or k["gobos"].ndim != 4 or k["light_pos"].shape[0] < lights:
        raise ValueError(f"beams for {looks} x {lights} and gobos (G, Sg, Sg, C) expected")
    check_items(k["look"], k["light"], k["tile"], looks, lights, tiles, k["gobo"], k["gobos"].shape[0])
    if texels.numel():
        used = rows[:lights] > 0
        if bool(used.any()):
            start = offset[:lights][used]
            if int((start + 2 * rows[:lights][used] ** 2).max()) > texels.numel() or int(start.min()) < 0 \
                    or (texels.dtype == torch.float16 and bool((start % 2).any())):
                raise ValueError("a distance map outside the texel buffer, or a float16 one at an odd offset")
        if int((2 * rows * rows).max()) >= 1 << 31:
            raise ValueError("a distance map of 2^31 texels or more")
        if bool(used.any()):  # the bound tables the kernel reads for every mapped light
            bounds, bound_offset = bound_tables(scene.shadow_texels, texels, offset[:lights], rows[:lights])
            cells = torch.tensor([bound_cells(int(h)) for h in rows[:lights].tolist()])
            ends = bound_offset + torch.where(rows[:lights] > 0, 12 * cells * cells, 0)
            if bounds.dtype != torch.float32 or not bounds.is_contiguous() or int(ends.max()) > bounds.numel():
                raise ValueError("a bound table outside its buffer (float32 expected)")
            # the ray runs of the fog rays (where a ray is lit or shadowed for sure: no lookup)
            runs, runs_offset = scene_runs(scene, texels, offset, rows, lights)
            ends = torch.where(runs_offset >= 0, runs_offset + tiles * run_blocks(size) * RUN_VALUES, 0)
            if runs.dtype != torch.float32 or not runs.is_contiguous() or runs_offset.shape != (lights,) \
                    or int(ends.max()) > runs.numel():
                raise ValueError("ray runs outside their buffer (float32 expected)")
            runs_offset = torch.cat([runs_offset, torch.full((lights_all - lights,), -1, dtype=torch.long)])
    module(
        items.shape[0], size, k["jitter"].shape[2], k["gobos"].shape[1], k["gobos"].shape[3], int(lights),
        int(steps), tiles, *(k[name].data_ptr() for name in (
            "look", "light", "tile", "view", "t_max", "jitter", "camera", "light_pos", "intensity", "frame",
            "half", "cos", "tan", "isw", "rgb", "gobo", "gobos", "sigma_t", "sigma_s", "anisotropy")),
        texels.data_ptr() if texels.numel() else None, texels.dtype == torch.float16,
        offset.data_ptr(), rows.data_ptr(), bounds.data_ptr() if bounds is not None else None,
        bound_offset.data_ptr(), runs.data_ptr() if runs is not None else None, runs_offset.data_ptr(),
        out.data_ptr(), torch.get_num_threads(),
    )
