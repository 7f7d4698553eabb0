// The cloth solver's substeps in plain C++: the same physics as the torch backend
// (torch_backend.py, TorchBackend._substep and _keep_sides), one chunk of envs per call.
//
// Why: the torch substep is a few hundred small gathers and scatters; compiled, they
// became one 16k-line kernel whose emulated vector gathers, bounds checks and 40
// Python calls per env step cost more than the arithmetic. Here every phase is one
// loop over the chunk's particles, edges or faces, and the keep-sides rule tests
// exactly the faces whose bound allows a crossing (no fixed candidate count).
//
// Layout: every array is row-major and contiguous, float32 unless noted; particles
// are (B, P, 3), flat index b * P + i; int arrays are int64. No allocation escapes a
// call; the caller (cpp_backend.py, through ctypes, which releases the GIL) owns all
// buffers, and checks fcvp_cloth_layout() against its own structs on loading.
//
// The constants the torch substeps share come from constants.py, as -D defines.

#if !defined(FCVP_EPS) || !defined(FCVP_AXIS_EPS) || !defined(FCVP_PARALLEL_EPS) || \
    !defined(FCVP_TOUCH_DIST) || !defined(FCVP_SIDE_PASSES)
#error "build through cpp_backend.py, which passes constants.py's values as -D defines"
#endif

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace {

constexpr float kEps = FCVP_EPS;
constexpr float kAxisEps = FCVP_AXIS_EPS;
constexpr float kParallelEps = FCVP_PARALLEL_EPS;
constexpr float kTouchDist = FCVP_TOUCH_DIST;
constexpr int kSidePasses = FCVP_SIDE_PASSES;
constexpr float kInf = std::numeric_limits<float>::infinity();

struct V3 {
  float x, y, z;
};
inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(float s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline float dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross(V3 a, V3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float clamp01(float t) { return std::min(std::max(t, 0.0f), 1.0f); }
inline V3 load(const float* p) { return {p[0], p[1], p[2]}; }
inline void store(float* p, V3 v) {
  p[0] = v.x;
  p[1] = v.y;
  p[2] = v.z;
}
inline void add(float* p, V3 v) {
  p[0] += v.x;
  p[1] += v.y;
  p[2] += v.z;
}

// capsule_sdf (colliders.py): distance to the surface, outward normal.
inline float capsule_sdf(V3 x, V3 a, V3 b, float r, V3* n) {
  V3 ab = b - a, ap = x - a;
  float t = clamp01(dot(ap, ab) / (dot(ab, ab) + kEps));
  V3 diff = ap - t * ab;
  float norm = std::sqrt(dot(diff, diff));
  if (norm > kAxisEps) {
    *n = (1.0f / (norm + kEps)) * diff;
  } else {  // on the axis: a fixed perpendicular exit, as in torch
    V3 f = cross(ab, {1.0f, 1.0f, 1.0f});
    *n = (1.0f / (std::sqrt(dot(f, f)) + kEps)) * f;
  }
  return norm - r;
}

inline float sign(float v) { return v > 0 ? 1.0f : (v < 0 ? -1.0f : 0.0f); }

// box_sdf (colliders.py); rot holds the box axes as columns, row-major 3x3.
inline float box_sdf(V3 x, V3 c, const float* rot, V3 half, V3* n) {
  V3 rel = x - c;
  V3 axes[3] = {{rot[0], rot[3], rot[6]}, {rot[1], rot[4], rot[7]}, {rot[2], rot[5], rot[8]}};
  float h[3] = {half.x, half.y, half.z};
  float q[3], ex[3], out[3];
  for (int j = 0; j < 3; ++j) {
    q[j] = dot(axes[j], rel);
    ex[j] = std::fabs(q[j]) - h[j];
    out[j] = std::max(ex[j], 0.0f);
  }
  float out_dist = std::sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]);
  float deepest = std::max(ex[0], std::max(ex[1], ex[2]));
  float in_dist = std::min(deepest, 0.0f);
  bool is_out = out_dist > 0;
  V3 normal{0, 0, 0};
  for (int j = 0; j < 3; ++j) {
    float g;
    if (is_out) {
      g = sign(q[j]) * out[j] / (out_dist + kEps);
    } else {
      g = (ex[j] >= deepest) ? sign(q[j] + kEps) : 0.0f;
    }
    normal = normal + g * axes[j];
  }
  *n = normal;
  return out_dist + in_dist;
}

// _first_root: smaller root of a2 t^2 + 2 b1 t + c0 = 0, inf where none.
inline float first_root(float a2, float b1, float c0) {
  float disc = b1 * b1 - a2 * c0;
  float root = (-b1 - std::sqrt(std::max(disc, 0.0f))) / std::max(a2, kEps);
  return (disc >= 0 && a2 > kEps) ? root : kInf;
}

inline float capsule_toi(V3 start, V3 move, V3 a, V3 b, float r) {
  V3 axis = b - a;
  float length = std::sqrt(dot(axis, axis));
  V3 u = (1.0f / (length + kEps)) * axis;
  V3 rel = start - a;
  float r2 = r * r;
  V3 d_perp = move - dot(move, u) * u;
  V3 m_perp = rel - dot(rel, u) * u;
  float t_side = first_root(dot(d_perp, d_perp), dot(d_perp, m_perp), dot(m_perp, m_perp) - r2);
  float s = dot(rel + std::min(t_side, 1e6f) * move, u);
  if (!(s >= 0 && s <= length)) t_side = kInf;
  float dd = dot(move, move);
  V3 rb = start - b;
  float t_a = first_root(dd, dot(move, rel), dot(rel, rel) - r2);
  float t_b = first_root(dd, dot(move, rb), dot(rb, rb) - r2);
  float t = std::min(t_side, std::min(t_a, t_b));
  return t >= 0 ? t : kInf;
}

inline float box_toi(V3 start, V3 move, V3 c, const float* rot, V3 half) {
  V3 rel = start - c;
  V3 axes[3] = {{rot[0], rot[3], rot[6]}, {rot[1], rot[4], rot[7]}, {rot[2], rot[5], rot[8]}};
  float h[3] = {half.x, half.y, half.z};
  float t_in = -kInf, t_out = kInf;
  for (int j = 0; j < 3; ++j) {
    float p = dot(axes[j], rel), d = dot(axes[j], move);
    float inv = 1.0f / (std::fabs(d) < kEps ? kEps : d);
    float t1 = (-h[j] - p) * inv, t2 = (h[j] - p) * inv;
    t_in = std::max(t_in, std::min(t1, t2));
    t_out = std::min(t_out, std::max(t1, t2));
  }
  bool hit = (t_in <= t_out) && (t_out >= 0);
  return (hit && t_in >= 0) ? t_in : kInf;
}

// capsule_surface_motion (colliders.py): how far a moving capsule carries the surface
// nearest x, its end points displaced by da and db.
inline V3 surface_motion(V3 x, V3 a, V3 b, V3 da, V3 db) {
  V3 ab = b - a;
  float t = clamp01(dot(x - a, ab) / (dot(ab, ab) + kEps));
  return da + t * (db - da);
}

// segment_capsule_sdf: returns dist, writes the normal and the segment parameter s.
inline float segment_capsule_sdf(V3 p, V3 q, V3 a, V3 b, float radius, V3* n, float* s_out) {
  V3 d1 = q - p, d2 = b - a, r = p - a;
  float aa = dot(d1, d1), ee = dot(d2, d2), bb = dot(d1, d2);
  float cc = dot(d1, r), ff = dot(d2, r);
  float s = clamp01((bb * ff - cc * ee) / std::max(aa * ee - bb * bb, kParallelEps));
  float t = clamp01((bb * s + ff) / std::max(ee, kParallelEps));
  s = clamp01((bb * t - cc) / std::max(aa, kParallelEps));
  V3 diff = r + s * d1 - t * d2;
  float dist = std::sqrt(dot(diff, diff));
  *n = (1.0f / std::max(dist, kEps)) * diff;
  *s_out = s;
  return dist - radius;
}

// segment_crosses_triangle (Moeller-Trumbore).
inline bool crosses(V3 start, V3 move, V3 v0, V3 v1, V3 v2) {
  V3 e1 = v1 - v0, e2 = v2 - v0;
  V3 h = cross(move, e2);
  float a = dot(e1, h);
  if (!(std::fabs(a) > kParallelEps)) return false;
  float inv = 1.0f / a;
  V3 s = start - v0;
  float u = inv * dot(s, h);
  V3 q = cross(s, e1);
  float v = inv * dot(move, q);
  float t = inv * dot(e2, q);
  return u >= 0 && v >= 0 && u + v <= 1 && t >= 0 && t <= 1;
}

}  // namespace

extern "C" {

// Static description of a chunk of B envs (ClothModel plus the solver's tables).
struct Model {
  int64_t B, P, K, E, T, num_colors, num_jacobi, iterations, edge_collision;
  const float* mass;       // (B, P)
  const float* free;       // (B, P) 1 for simulated particles
  const int64_t* pin_index;  // (B, K)
  const uint8_t* pin_mask;   // (B, K)
  const float* body_mass;    // (B,)
  const float* patch_mass;   // (B,)
  // per env parameters (B,)
  const float *damping, *mu_s, *mu_k, *thickness, *grip_compliance, *grip_damping, *max_speed;
  // Gauss-Seidel colours: constraints [color_start[c], color_start[c + 1])
  const int64_t* color_start;  // (num_colors + 1,)
  const int64_t *gs_i, *gs_j;  // flat particle indices
  const float *gs_rest, *gs_wi, *gs_wj, *gs_full;
  // Jacobi constraints
  const int64_t *jac_i, *jac_j;
  const float *jac_rest, *jac_wi, *jac_wj, *jac_scale;
  const uint8_t* jac_unilateral;
  const int64_t* edges;  // (B, E, 2)
  const int64_t* faces;  // (B, T, 3)
};

// One env step's inputs and outputs. x, v, gp, gv are updated in place.
struct Step {
  int64_t S, Nc, Nb;
  float h;
  const float* gravity;  // (3,)
  float *x, *v;    // (B, P, 3)
  float *gp, *gv;  // (B, 3)
  const float* rels;     // (S, B, K, 3) grasped offsets, world frame
  const float* targets;  // (S, B, 3)
  const float* v_target;  // (B, 3)
  const float *cap_a, *cap_b, *cap_r;  // (B, Nc, 3), (B, Nc, 3), (B, Nc)
  const uint8_t* cap_on;               // (B, Nc)
  const float *box_c, *box_rot, *box_half;  // (B, Nb, 3), (B, Nb, 3, 3), (B, Nb, 3)
  const uint8_t* box_on;                    // (B, Nb)
  // moving capsules (null: static): axis end points at the substeps' boundaries,
  // (S + 1, B, Nc, 3) each; substep s moves them from row s to row s + 1
  const float *cap_a_path, *cap_b_path;
  float* f_pin;  // (B, 3) sums over the substeps
  float* f_vec;  // (B, Nc + Nb, 3)
  float* f_mag;  // (B, Nc + Nb)
  float* sides_undone;  // (B,) face-axis crossings the keep-sides rule undid
};

}  // extern "C"

namespace {

// One letter per field type, as cpp_backend.py spells its ctypes fields.
template <class T>
struct Tag;
template <>
struct Tag<int64_t> { static constexpr char value = 'q'; };
template <>
struct Tag<float> { static constexpr char value = 'f'; };
template <>
struct Tag<float*> { static constexpr char value = 'F'; };
template <>
struct Tag<const float*> { static constexpr char value = 'F'; };
template <>
struct Tag<const int64_t*> { static constexpr char value = 'Q'; };
template <>
struct Tag<const uint8_t*> { static constexpr char value = 'U'; };

#define FCVP_MODEL_FIELDS(X)                                                               \
  X(Model, B) X(Model, P) X(Model, K) X(Model, E) X(Model, T) X(Model, num_colors)         \
  X(Model, num_jacobi) X(Model, iterations) X(Model, edge_collision) X(Model, mass)        \
  X(Model, free) X(Model, pin_index) X(Model, pin_mask) X(Model, body_mass)                \
  X(Model, patch_mass) X(Model, damping) X(Model, mu_s) X(Model, mu_k) X(Model, thickness) \
  X(Model, grip_compliance) X(Model, grip_damping) X(Model, max_speed)                     \
  X(Model, color_start) X(Model, gs_i) X(Model, gs_j) X(Model, gs_rest) X(Model, gs_wi)    \
  X(Model, gs_wj) X(Model, gs_full) X(Model, jac_i) X(Model, jac_j) X(Model, jac_rest)     \
  X(Model, jac_wi) X(Model, jac_wj) X(Model, jac_scale) X(Model, jac_unilateral)           \
  X(Model, edges) X(Model, faces)
#define FCVP_STEP_FIELDS(X)                                                                \
  X(Step, S) X(Step, Nc) X(Step, Nb) X(Step, h) X(Step, gravity) X(Step, x) X(Step, v)     \
  X(Step, gp) X(Step, gv) X(Step, rels) X(Step, targets) X(Step, v_target) X(Step, cap_a)  \
  X(Step, cap_b) X(Step, cap_r) X(Step, cap_on) X(Step, box_c) X(Step, box_rot)            \
  X(Step, box_half) X(Step, box_on) X(Step, cap_a_path) X(Step, cap_b_path) X(Step, f_pin) X(Step, f_vec) X(Step, f_mag)           \
  X(Step, sides_undone)

}  // namespace

extern "C" {

void fcvp_cloth_advance(const Model* m, Step* st) {
  const int64_t B = m->B, P = m->P, K = m->K, E = m->E, T = m->T;
  const int64_t Nc = st->Nc, Nb = st->Nb, C = Nc + Nb;
  const float h = st->h, inv_h2 = 1.0f / (h * h);
  const V3 g = load(st->gravity);
  std::vector<float> xp(B * P * 3), dx(B * P * 3), near_d(B * P), count(B * P);
  std::vector<int64_t> near_c(B * P);
  std::vector<V3> patch(K), patch_old(K);
  std::vector<float> pen(K);
  std::vector<V3> pen_n(K);
  struct Hit {
    int64_t i, j, c;
    V3 n;
    float mi, mj;
  };
  std::vector<Hit> hits;
  std::vector<int64_t> cand;
  std::vector<uint8_t> before, now, stuck;
  std::vector<float> out, held, left;
  std::vector<V3> gpp(B), f_robot(B);
  // the capsules at the substep's end; with their displacements over it where they move
  const bool moving = st->cap_a_path != nullptr;
  const float *cap_a = st->cap_a, *cap_b = st->cap_b;
  std::vector<float> cap_da(moving ? B * Nc * 3 : 0), cap_db(cap_da.size()), xref(P * 3);
  auto carried = [&](int64_t b, int64_t c, V3 p) {  // the surface motion nearest p
    const int64_t q = (b * Nc + c) * 3;
    return surface_motion(p, load(cap_a + q), load(cap_b + q), load(&cap_da[q]), load(&cap_db[q]));
  };

  auto sdf = [&](int64_t b, int64_t c, V3 p, V3* n, bool* on) -> float {
    if (c < Nc) {
      *on = st->cap_on[b * Nc + c] != 0;
      return capsule_sdf(p, load(cap_a + (b * Nc + c) * 3), load(cap_b + (b * Nc + c) * 3),
                         st->cap_r[b * Nc + c], n);
    }
    int64_t k = c - Nc;
    *on = st->box_on[b * Nb + k] != 0;
    return box_sdf(p, load(st->box_c + (b * Nb + k) * 3), st->box_rot + (b * Nb + k) * 9,
                   load(st->box_half + (b * Nb + k) * 3), n);
  };

  for (int64_t s = 0; s < st->S; ++s) {
    float* x = st->x;
    if (moving) {
      const float* a0 = st->cap_a_path + s * B * Nc * 3;
      const float* b0 = st->cap_b_path + s * B * Nc * 3;
      cap_a = a0 + B * Nc * 3;
      cap_b = b0 + B * Nc * 3;
      for (int64_t n = 0; n < B * Nc * 3; ++n) {
        cap_da[n] = cap_a[n] - a0[n];
        cap_db[n] = cap_b[n] - b0[n];
      }
    }
    // 1. predict the free particles
    for (int64_t b = 0; b < B; ++b) {
      const float decay = std::exp(-m->damping[b] * h), vmax = m->max_speed[b];
      for (int64_t i = b * P; i < (b + 1) * P; ++i) {
        float f = m->free[i];
        V3 v = decay * load(st->v + i * 3) + (h * f) * g;
        float speed = std::sqrt(dot(v, v));
        v = std::min(vmax / (speed + kEps), 1.0f) * v;
        store(st->v + i * 3, v);
        store(&xp[i * 3], load(x + i * 3) + (h * f) * v);
      }
    }
    // 2. gripper body: damper to the target velocity, gravity on the grasped cloth,
    //    the compliant pin to the target; the grasped patch follows it rigidly
    for (int64_t b = 0; b < B; ++b) {
      const float M = m->body_mass[b];
      V3 vt = load(st->v_target + b * 3), gv = load(st->gv + b * 3), gp = load(st->gp + b * 3);
      V3 gv_damped = vt + (1.0f / (1.0f + m->grip_damping[b] * h / M)) * (gv - vt);
      V3 fr = (M / h) * (gv_damped - gv);
      V3 gv2 = gv_damped + (h * (m->patch_mass[b] / M)) * g;
      V3 p = gp + h * gv2;
      V3 target = load(st->targets + (s * B + b) * 3);
      V3 dl = (-1.0f / (1.0f / M + m->grip_compliance[b] * inv_h2)) * (p - target);
      gpp[b] = p + (1.0f / M) * dl;
      f_robot[b] = fr + inv_h2 * dl;
    }
    const float* rel = st->rels + s * B * K * 3;
    auto set_pins = [&](int64_t b) {
      for (int64_t k = 0; k < K; ++k)
        if (m->pin_mask[b * K + k])
          store(&xp[(b * P + m->pin_index[b * K + k]) * 3], gpp[b] + load(rel + (b * K + k) * 3));
    };
    for (int64_t b = 0; b < B; ++b) set_pins(b);

    // 3. distance constraints: Gauss-Seidel colours, then the Jacobi rest
    for (int64_t it = 0; it < m->iterations; ++it) {
      for (int64_t c = 0; c < m->num_colors; ++c) {
        for (int64_t n = m->color_start[c]; n < m->color_start[c + 1]; ++n) {
          float* pi = &xp[m->gs_i[n] * 3];
          float* pj = &xp[m->gs_j[n] * 3];
          V3 d = load(pi) - load(pj);
          float len = std::sqrt(dot(d, d));
          V3 imp = (-(len - m->gs_rest[n]) * m->gs_full[n] / (len + kEps)) * d;
          add(pi, m->gs_wi[n] * imp);
          add(pj, -m->gs_wj[n] * imp);
        }
      }
      std::fill(dx.begin(), dx.end(), 0.0f);
      for (int64_t n = 0; n < m->num_jacobi; ++n) {
        const int64_t i = m->jac_i[n], j = m->jac_j[n];
        V3 d = load(&xp[i * 3]) - load(&xp[j * 3]);
        float len = std::sqrt(dot(d, d));
        float c = len - m->jac_rest[n];
        if (m->jac_unilateral[n]) c = std::max(c, 0.0f);
        V3 imp = (-c * m->jac_scale[n] / (len + kEps)) * d;
        add(&dx[i * 3], m->jac_wi[n] * imp);
        add(&dx[j * 3], -m->jac_wj[n] * imp);
      }
      for (int64_t b = 0; b < B; ++b) {
        for (int64_t k = 0; k < K; ++k)
          if (m->pin_mask[b * K + k])
            gpp[b] = gpp[b] + load(&dx[(b * P + m->pin_index[b * K + k]) * 3]);
      }
      for (int64_t n = 0; n < B * P * 3; ++n) xp[n] += dx[n];
      for (int64_t b = 0; b < B; ++b) set_pins(b);
    }

    for (int64_t b = 0; b < B; ++b) {
      const float M = m->body_mass[b], thick = m->thickness[b];
      const float mu_s = m->mu_s[b], mu_k = m->mu_k[b];
      float* fv = st->f_vec + b * C * 3;
      float* fm = st->f_mag + b * C;
      V3 gp = load(st->gp + b * 3);
      // 4. swept collision of the grasped patch (collide and slide)
      if (C > 0 && K > 0) {
        float t_min = kInf;
        int64_t best = 0;
        for (int64_t k = 0; k < K; ++k) {
          const bool real = m->pin_mask[b * K + k] != 0;
          patch_old[k] = real ? load(x + (b * P + m->pin_index[b * K + k]) * 3) : V3{0, 0, 0};
          const V3 move = gpp[b] + load(rel + (b * K + k) * 3) - patch_old[k];
          for (int64_t c = 0; c < C; ++c) {
            float toi, dist;
            bool on;
            V3 n, mv = move;
            if (c < Nc) {
              V3 a = load(cap_a + (b * Nc + c) * 3), bb = load(cap_b + (b * Nc + c) * 3);
              float r = st->cap_r[b * Nc + c] + thick;
              V3 start = patch_old[k];
              if (moving) {  // the motion relative to the moving surface, in its new frame
                V3 shift = carried(b, c, start);
                start = start + shift;
                mv = mv - shift;
              }
              toi = capsule_toi(start, mv, a, bb, r);
              dist = capsule_sdf(start, a, bb, r, &n);
              on = st->cap_on[b * Nc + c] != 0;
            } else {
              int64_t q = c - Nc;
              V3 half = load(st->box_half + (b * Nb + q) * 3) + V3{thick, thick, thick};
              const float* rot = st->box_rot + (b * Nb + q) * 9;
              V3 ctr = load(st->box_c + (b * Nb + q) * 3);
              toi = box_toi(patch_old[k], move, ctr, rot, half);
              dist = box_sdf(patch_old[k], ctr, rot, half, &n);
              on = st->box_on[b * Nb + q] != 0;
            }
            if (dist < kTouchDist && dot(mv, n) < 0) toi = 0.0f;
            if (!(on && real)) toi = kInf;
            if (toi < t_min) {  // the first minimum, as torch's min
              t_min = toi;
              best = k * C + c;
            }
          }
        }
        const int64_t hk = best / C, hc = best % C;
        V3 shift{0, 0, 0};  // how far the hit capsule carries the hit particle
        if (moving && hc < Nc) shift = carried(b, hc, patch_old[hk]);
        V3 hit_move = gpp[b] + load(rel + (b * K + hk) * 3) - patch_old[hk];
        if (moving) hit_move = hit_move - shift;
        V3 point = (moving ? patch_old[hk] + shift : patch_old[hk]) + std::min(t_min, 1.0f) * hit_move;
        V3 normal;
        bool on;
        sdf(b, hc, point, &normal, &on);
        t_min = std::min(t_min, 1.0f);
        V3 start = gp, move = gpp[b] - gp;
        if (moving && Nc > 0) {  // slide over the surface as it moves: relative motion
          start = gp + shift;
          move = move - shift;
        }
        V3 rest = (1.0f - t_min) * move;
        float into = std::min(dot(rest, normal), 0.0f);
        V3 tangent = rest - into * normal;
        float t_len = std::sqrt(dot(tangent, tangent));
        float load_ = -into;
        float keep = t_len < mu_s * load_ ? 0.0f : std::max(1.0f - mu_k * load_ / (t_len + kEps), 0.0f);
        V3 new_gpp = t_min < 1.0f ? start + t_min * move + keep * tangent : gpp[b];
        V3 f_patch = (M * inv_h2) * (gpp[b] - new_gpp);
        add(fv + hc * 3, f_patch);
        fm[hc] += std::sqrt(dot(f_patch, f_patch));
        gpp[b] = new_gpp;
      }
      for (int64_t k = 0; k < K; ++k) patch[k] = gpp[b] + load(rel + (b * K + k) * 3);

      // 5. discrete collision and friction, collider by collider
      for (int64_t i = b * P; i < (b + 1) * P; ++i) {
        near_d[i] = kInf;
        near_c[i] = 0;
      }
      for (int64_t c = 0; c < C; ++c) {
        if (K > 0) {  // the patch first: its rotation may still press it in
          int64_t deepest = 0;
          float most = -1.0f;
          bool on;
          for (int64_t k = 0; k < K; ++k) {
            float d = sdf(b, c, patch[k], &pen_n[k], &on);
            pen[k] = (on && m->pin_mask[b * K + k]) ? std::max(thick - d, 0.0f) : 0.0f;
            if (pen[k] > most) {
              most = pen[k];
              deepest = k;
            }
          }
          V3 push = pen[deepest] * pen_n[deepest];
          gpp[b] = gpp[b] + push;
          for (int64_t k = 0; k < K; ++k) patch[k] = patch[k] + push;
          V3 f = (M * inv_h2) * push;
          add(fv + c * 3, -1.0f * f);
          fm[c] += std::sqrt(dot(f, f));
        }
        V3 f_sum{0, 0, 0};
        float f_abs = 0.0f;
        for (int64_t i = b * P; i < (b + 1) * P; ++i) {
          V3 p = load(&xp[i * 3]), n;
          bool on;
          float d = sdf(b, c, p, &n, &on);
          if (c < Nc && on && d < near_d[i]) {
            near_d[i] = d;
            near_c[i] = c;
          }
          float pe = (on && m->free[i] > 0) ? std::max(thick - d, 0.0f) : 0.0f;
          if (!(pe > 0)) continue;
          p = p + pe * n;
          V3 disp = p - load(x + i * 3);
          // friction acts on the slip over a moving surface
          if (moving && c < Nc) disp = disp - carried(b, c, p);
          V3 tangent = disp - dot(disp, n) * n;
          float t_len = std::sqrt(dot(tangent, tangent));
          float frac = t_len < mu_s * pe ? 1.0f : std::min(mu_k * pe / (t_len + kEps), 1.0f);
          p = p - frac * tangent;
          store(&xp[i * 3], p);
          V3 corr = pe * n - frac * tangent;
          f_sum = f_sum + m->mass[i] * corr;
          f_abs += m->mass[i] * std::sqrt(dot(corr, corr));
        }
        add(fv + c * 3, -inv_h2 * f_sum);
        fm[c] += f_abs * inv_h2;
      }

      const bool sides = m->edge_collision && Nc > 0;
      if (sides) {  // every mesh edge against its nearer end point's nearest capsule
        hits.clear();
        const float* mass = m->mass + b * P;
        const float* fr = m->free + b * P;
        for (int64_t i = b * P; i < (b + 1) * P; ++i) count[i] = 0.0f;
        for (int64_t e = 0; e < E; ++e) {
          const int64_t i = m->edges[(b * E + e) * 2], j = m->edges[(b * E + e) * 2 + 1];
          if (i == j) continue;  // padding
          const int64_t c = near_d[b * P + i] <= near_d[b * P + j] ? near_c[b * P + i] : near_c[b * P + j];
          if (!st->cap_on[b * Nc + c]) continue;
          V3 n;
          float sp;
          float d = segment_capsule_sdf(load(&xp[(b * P + i) * 3]), load(&xp[(b * P + j) * 3]),
                                        load(cap_a + (b * Nc + c) * 3),
                                        load(cap_b + (b * Nc + c) * 3), st->cap_r[b * Nc + c],
                                        &n, &sp);
          float pe = (sp > 0.0f && sp < 1.0f) ? std::max(-d, 0.0f) : 0.0f;
          if (!(pe > 0)) continue;
          float wi = fr[i], wj = fr[j];
          float denom = std::max((1 - sp) * (1 - sp) * wi + sp * sp * wj, kEps);
          hits.push_back({i, j, c, n, std::min((1 - sp) * wi / denom, 2.0f) * pe,
                          std::min(sp * wj / denom, 2.0f) * pe});
          count[b * P + i] += 1.0f;
          count[b * P + j] += 1.0f;
        }
        for (const Hit& hit : hits) {
          float mi = hit.mi / std::max(count[b * P + hit.i], 1.0f);
          float mj = hit.mj / std::max(count[b * P + hit.j], 1.0f);
          add(&xp[(b * P + hit.i) * 3], mi * hit.n);
          add(&xp[(b * P + hit.j) * 3], mj * hit.n);
          float push = mass[hit.i] * mi + mass[hit.j] * mj;
          add(fv + hit.c * 3, (-push * inv_h2) * hit.n);
          fm[hit.c] += push * inv_h2;
        }
      }
      for (int64_t k = 0; k < K; ++k)
        if (m->pin_mask[b * K + k]) store(&xp[(b * P + m->pin_index[b * K + k]) * 3], patch[k]);

      if (sides) {  // keep-sides: no face may newly cross a capsule's axis
        const int64_t* tri = m->faces + b * T * 3;
        // this env's particles where they were relative to the capsules: carried by
        // their nearest capsule's motion where it moves
        const float* xb = x + b * P * 3;
        if (moving) {
          for (int64_t i = 0; i < P; ++i)
            store(&xref[i * 3], load(xb + i * 3) + carried(b, near_c[b * P + i], load(xb + i * 3)));
          xb = xref.data();
        }
        float* xpb = &xp[b * P * 3];
        auto corner = [&](const float* pos, int64_t f, int q) {
          return load(pos + tri[f * 3 + q] * 3);
        };
        // candidates: faces whose six corners (at x and xp) lie near enough an axis
        cand.clear();
        for (int64_t f = 0; f < T; ++f) {
          if (tri[f * 3] == tri[f * 3 + 1]) continue;  // padding
          V3 v[6] = {corner(xb, f, 0),  corner(xb, f, 1),  corner(xb, f, 2),
                     corner(xpb, f, 0), corner(xpb, f, 1), corner(xpb, f, 2)};
          V3 centre{0, 0, 0};
          for (auto& p : v) centre = centre + p;
          centre = (1.0f / 6.0f) * centre;
          float reach2 = 0.0f;
          for (auto& p : v) reach2 = std::max(reach2, dot(p - centre, p - centre));
          const float reach = std::sqrt(reach2);
          for (int64_t c = 0; c < Nc; ++c) {
            if (!st->cap_on[b * Nc + c]) continue;
            V3 a = load(cap_a + (b * Nc + c) * 3), ab = load(cap_b + (b * Nc + c) * 3) - a;
            V3 ac = centre - a;
            float t = clamp01(dot(ac, ab) / (dot(ab, ab) + kEps));
            V3 off = ac - t * ab;
            if (std::sqrt(dot(off, off)) - reach <= 0.0f) {
              cand.push_back(f);
              break;
            }
          }
        }
        const int64_t F = cand.size();
        auto test = [&](const float* pos, std::vector<uint8_t>& res) {
          res.assign(F * Nc, 0);
          for (int64_t k = 0; k < F; ++k) {
            V3 v0 = corner(pos, cand[k], 0), v1 = corner(pos, cand[k], 1), v2 = corner(pos, cand[k], 2);
            for (int64_t c = 0; c < Nc; ++c) {
              if (!st->cap_on[b * Nc + c]) continue;
              V3 a = load(cap_a + (b * Nc + c) * 3), bb = load(cap_b + (b * Nc + c) * 3);
              res[k * Nc + c] = crosses(a, bb - a, v0, v1, v2);
            }
          }
        };
        test(xb, before);
        test(xpb, now);
        bool any = false;
        for (int64_t n = 0; n < F * Nc; ++n) any |= now[n] && !before[n];
        if (any) {
          out.assign(xpb, xpb + P * 3);
          held.assign(Nc, 0.0f);
          stuck.assign(P, 0);
          for (int pass = 0; pass < kSidePasses; ++pass) {
            if (pass > 0) test(out.data(), now);
            for (int64_t k = 0; k < F; ++k) {
              bool face = false;
              for (int64_t c = 0; c < Nc; ++c) {
                bool hit = now[k * Nc + c] && !before[k * Nc + c];
                held[c] += hit;
                face |= hit;
              }
              if (face)
                for (int q = 0; q < 3; ++q) stuck[tri[cand[k] * 3 + q]] = 1;
            }
            for (int64_t i = 0; i < P; ++i) {
              const bool back = stuck[i] && m->free[b * P + i] > 0;
              for (int q = 0; q < 3; ++q) out[i * 3 + q] = back ? xb[i * 3 + q] : xpb[i * 3 + q];
            }
          }
          // still crossing after the passes: that env's cloth does not move this substep
          test(out.data(), now);
          left.assign(Nc, 0.0f);
          float total_left = 0.0f;
          for (int64_t k = 0; k < F; ++k)
            for (int64_t c = 0; c < Nc; ++c) {
              float hit = now[k * Nc + c] && !before[k * Nc + c];
              left[c] += hit;
              total_left += hit;
            }
          if (total_left > 0)
            for (int64_t i = 0; i < P; ++i)
              if (m->free[b * P + i] > 0)
                for (int q = 0; q < 3; ++q) out[i * 3 + q] = xb[i * 3 + q];
          float held_sum = 0.0f;
          for (int64_t c = 0; c < Nc; ++c) {
            held[c] += left[c];
            held_sum += held[c];
          }
          st->sides_undone[b] += held_sum;
          V3 f{0, 0, 0};
          float f_abs = 0.0f;
          const float* mass = m->mass + b * P;
          for (int64_t i = 0; i < P; ++i) {
            V3 d = load(&out[i * 3]) - load(xpb + i * 3);
            f = f + mass[i] * d;
            f_abs += mass[i] * std::sqrt(dot(d, d));
          }
          for (int64_t c = 0; c < Nc; ++c) {
            float share = held[c] / std::max(held_sum, 1.0f);
            add(fv + c * 3, (-share * inv_h2) * f);
            fm[c] += f_abs * share * inv_h2;
          }
          std::copy(out.begin(), out.end(), xpb);
        }
      }
      // 6. velocities from positions
      for (int64_t i = b * P; i < (b + 1) * P; ++i) {
        store(st->v + i * 3, (1.0f / h) * (load(&xp[i * 3]) - load(x + i * 3)));
        store(x + i * 3, load(&xp[i * 3]));
      }
      store(st->gv + b * 3, (1.0f / h) * (gpp[b] - gp));
      store(st->gp + b * 3, gpp[b]);
      add(st->f_pin + b * 3, -1.0f * f_robot[b]);
    }
  }
}

// "Model(size):name@offset<tag>,...;Step(...):...", which cpp_backend.py compares with its
// ctypes structs: a field added, dropped, moved or retyped on one side fails loudly.
const char* fcvp_cloth_layout() {
  static const std::string layout = [] {
    std::string out;
    auto field = [&out](const char* name, size_t offset, char tag) {
      out += name;
      out += "@" + std::to_string(offset) + tag + ",";
    };
#define FCVP_FIELD(S, f) field(#f, offsetof(S, f), Tag<decltype(S::f)>::value);
    out = "Model(" + std::to_string(sizeof(Model)) + "):";
    FCVP_MODEL_FIELDS(FCVP_FIELD)
    out.back() = ';';
    out += "Step(" + std::to_string(sizeof(Step)) + "):";
    FCVP_STEP_FIELDS(FCVP_FIELD)
    out.pop_back();
#undef FCVP_FIELD
    return out;
  }();
  return layout.c_str();
}

}  // extern "C"
