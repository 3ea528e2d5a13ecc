/* The forward models' training step, fused: many 13 -> H (ReLU) -> 5 MLPs, MSE, Adam.
 *
 * Built on first use by latentim/exploration/native.py (-O3 -march=native) and called
 * through ctypes; the lockstep engine's torch path computes the same thing with bmm.
 *
 * One model at a time, so that its weights and Adam moments (3 x 39 KB at H = 512) stay
 * in L2 over all its minibatches. A model's flat row is
 *     W1b [14][H]  (the 13 rows of w1, then b1)
 *     W2T [5][H]   (w2 transposed, so that every loop runs over the hidden units)
 *     b2  [5]
 * Per minibatch (size B, the last of an epoch may be shorter):
 *   forward   one group of VL hidden units at a time, its 19 weight vectors in registers,
 *             over the B samples; the output's partial sums are vectors, summed at the end;
 *   backward  one group at a time, its 19 gradient vectors in registers over the B samples;
 *   Adam      torch.optim.Adam's update (bias corrections in double), one pass.
 * The loss of a minibatch is the mean over its samples and the 5 outputs (Keras's mse).
 * Vectors are GCC/Clang vector extensions: AVX-512 where the machine has it, else 8 lanes.
 * The numbers do not depend on which: every lane's arithmetic is one hidden unit's, and
 * the one sum across units (the output layer's) is kept in 8 partial sums (RW) on both,
 * fed in the same order (an AVX-512 group of 16 units as its two halves, one after the
 * other), then added up in lane order.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#define N_IN 13
#define N_OUT 5
#define N_ROWS (N_IN + 1 + N_OUT)
#if defined(__AVX512F__)
#define VL 16
#else
#define VL 8
#endif
#define RW 8 /* the output layer's partial sums: the same width on every machine */
typedef float vf __attribute__((vector_size(VL * 4), aligned(4), may_alias));
typedef int32_t vi __attribute__((vector_size(VL * 4), aligned(4), may_alias));
typedef float vr __attribute__((vector_size(RW * 4), aligned(4), may_alias));

static inline vf ld(const float *p) { return *(const vf *)p; }
static inline void st(float *p, vf v) { *(vf *)p = v; }
static inline vf relu(vf a) { return (vf)((vi)a & (a > 0)); }
static inline vf mask_by(vf a, vf h) { return (vf)((vi)a & (h > 0)); }
static inline float hsum(vr v) {
    float s = 0;
    for (int l = 0; l < RW; l++) s += v[l];
    return s;
}
#if VL != RW
/* The two 8-unit halves of a 16-unit group: register views, or (a compiler without
 * __builtin_shufflevector) loads from where the group was just stored. */
#if defined(__clang__) || (defined(__GNUC__) && __GNUC__ >= 12)
#define HALVES(v, ptr, lo, hi)                                                    \
    do {                                                                          \
        (lo) = __builtin_shufflevector((v), (v), 0, 1, 2, 3, 4, 5, 6, 7);         \
        (hi) = __builtin_shufflevector((v), (v), 8, 9, 10, 11, 12, 13, 14, 15);   \
    } while (0)
#else
#define HALVES(v, ptr, lo, hi)               \
    do {                                     \
        (lo) = *(const vr *)(ptr);           \
        (hi) = *(const vr *)((ptr) + RW);    \
    } while (0)
#endif
#endif

typedef struct {
    float *hid;   /* [bsz][H] hidden activations */
    vr *opart;    /* [bsz][N_OUT] partial output sums */
    float *d;     /* [bsz][N_OUT] d loss / d output */
    float *grad;  /* [P] */
} Scratch;

/* The forward pass of B samples: hidden activations into sc->hid, the outputs' partial
 * sums into sc->opart (the output j of sample s is hsum(opart[s][j]) + b2[j]). */
static void forward(const float *restrict p, const float *restrict x1,
                    const int64_t *restrict rows, int B, int H, Scratch *sc) {
    const float *w2t = p + (N_IN + 1) * H;
    for (int q = 0; q < B * N_OUT; q++) sc->opart[q] = (vr){0};
    for (int i = 0; i < H; i += VL) {
        vf w1c[N_IN], w2c[N_OUT];
        for (int k = 0; k < N_IN; k++) w1c[k] = ld(p + k * H + i);
        for (int j = 0; j < N_OUT; j++) w2c[j] = ld(w2t + j * H + i);
        const vf b1c = ld(p + N_IN * H + i);
#if VL != RW
        vr w2lo[N_OUT], w2hi[N_OUT];
        for (int j = 0; j < N_OUT; j++) HALVES(w2c[j], w2t + j * H + i, w2lo[j], w2hi[j]);
#endif
        for (int s = 0; s < B; s++) {
            const float *x = x1 + rows[s] * (N_IN + 1);
            /* two accumulators: half the dependency chain of 13 FMAs */
            vf a0 = b1c + x[0] * w1c[0], a1 = x[1] * w1c[1];
            for (int k = 2; k + 1 < N_IN; k += 2) {
                a0 += x[k] * w1c[k];
                a1 += x[k + 1] * w1c[k + 1];
            }
            const vf a = relu(a0 + a1 + x[N_IN - 1] * w1c[N_IN - 1]);
            float *hid = sc->hid + (int64_t)s * H + i;
            st(hid, a);
            vr *op = sc->opart + s * N_OUT;
#if VL == RW
            for (int j = 0; j < N_OUT; j++) op[j] += a * w2c[j];
#else
            vr a_lo, a_hi;
            HALVES(a, hid, a_lo, a_hi);
            for (int j = 0; j < N_OUT; j++) {
                vr acc = op[j];
                acc += a_lo * w2lo[j]; /* the 8-lane build's two groups, in their order */
                acc += a_hi * w2hi[j];
                op[j] = acc;
            }
#endif
        }
    }
}

static inline float output(const float *p, int H, const Scratch *sc, int s, int j) {
    return hsum(sc->opart[s * N_OUT + j]) + p[N_ROWS * H + j];
}

/* d loss / d output of the minibatch: the loss is the mean over samples and outputs. */
static void output_gradient(const float *restrict p, const float *restrict y,
                            const int64_t *restrict rows, int B, int H, Scratch *sc) {
    const float scale = (float)(2.0 / (N_OUT * B));
    for (int s = 0; s < B; s++) {
        const float *ys = y + rows[s] * N_OUT;
        for (int j = 0; j < N_OUT; j++)
            sc->d[s * N_OUT + j] = (output(p, H, sc, s, j) - ys[j]) * scale;
    }
}

static void backward(const float *restrict p, const float *restrict x1,
                     const int64_t *restrict rows, int B, int H, Scratch *sc) {
    const float *w2t = p + (N_IN + 1) * H;
    float *grad = sc->grad;
    for (int i = 0; i < H; i += VL) {
        vf w2c[N_OUT], g1[N_IN + 1] = {0}, g2[N_OUT] = {0};
        for (int j = 0; j < N_OUT; j++) w2c[j] = ld(w2t + j * H + i);
        for (int s = 0; s < B; s++) {
            const float *x = x1 + rows[s] * (N_IN + 1);
            const float *ds = sc->d + s * N_OUT;
            const vf h = ld(sc->hid + (int64_t)s * H + i);
            vf dh = ds[0] * w2c[0];
            for (int j = 1; j < N_OUT; j++) dh += ds[j] * w2c[j];
            dh = mask_by(dh, h);
            for (int j = 0; j < N_OUT; j++) g2[j] += ds[j] * h;
            for (int k = 0; k < N_IN; k++) g1[k] += x[k] * dh;
            g1[N_IN] += dh;
        }
        for (int k = 0; k < N_IN + 1; k++) st(grad + k * H + i, g1[k]);
        for (int j = 0; j < N_OUT; j++) st(grad + (N_IN + 1 + j) * H + i, g2[j]);
    }
    for (int j = 0; j < N_OUT; j++) {
        float g = 0;
        for (int s = 0; s < B; s++) g += sc->d[s * N_OUT + j];
        grad[N_ROWS * H + j] = g;
    }
}

static void adam(float *restrict p, float *restrict m, float *restrict v,
                 const float *restrict grad, int64_t n_params, int64_t t, double lr,
                 double beta1, double beta2, float eps) {
    const float step_size = (float)(lr / (1.0 - pow(beta1, (double)t)));
    const float inv_bc2_sqrt = (float)(1.0 / sqrt(1.0 - pow(beta2, (double)t)));
    const float b1c = (float)(1.0 - beta1), b2 = (float)beta2, b2c = (float)(1.0 - beta2);
    for (int64_t q = 0; q < n_params; q++) {
        const float g = grad[q];
        const float mq = m[q] + b1c * (g - m[q]);
        const float vq = b2 * v[q] + b2c * g * g;
        m[q] = mq;
        v[q] = vq;
        p[q] -= step_size * mq / (sqrtf(vq) * inv_bc2_sqrt + eps);
    }
}

static int scratch_alloc(Scratch *sc, int bsz, int H, int64_t n_params) {
    sc->hid = malloc(sizeof(float) * (size_t)bsz * (size_t)H);
    sc->opart = malloc(sizeof(vr) * (size_t)bsz * N_OUT);
    sc->d = malloc(sizeof(float) * (size_t)bsz * N_OUT);
    sc->grad = malloc(sizeof(float) * (size_t)n_params);
    return (sc->hid && sc->opart && sc->d && sc->grad) ? 0 : -2;
}

static void scratch_free(Scratch *sc) {
    free(sc->hid);
    free(sc->opart);
    free(sc->d);
    free(sc->grad);
}

int latentim_vector_lanes(void) { return VL; }

/* out[u][r][:] = prediction of model models[u] for the point rows[u * rows_stride + r],
 * r < n_rows (rows_stride 0: every model predicts the same points). Returns 0, -1 when H
 * is not a multiple of the vector width, -2 when out of memory. */
int latentim_predict(const float *params, const int64_t *models, int64_t n_models,
                     int64_t n_params, const float *x1, const int64_t *rows, int64_t n_rows,
                     int64_t rows_stride, int H, float *out) {
    if (H % VL != 0 || n_params != (int64_t)N_ROWS * H + N_OUT) return -1;
    enum { BLOCK = 32 };
    Scratch sc;
    int rc = scratch_alloc(&sc, BLOCK, H, n_params);
    for (int64_t u = 0; rc == 0 && u < n_models; u++) {
        const float *p = params + models[u] * n_params;
        const int64_t *r_u = rows + u * rows_stride;
        for (int64_t start = 0; start < n_rows; start += BLOCK) {
            const int B = (int)(n_rows - start < BLOCK ? n_rows - start : BLOCK);
            forward(p, x1, r_u + start, B, H, &sc);
            float *o = out + (u * n_rows + start) * N_OUT;
            for (int s = 0; s < B; s++)
                for (int j = 0; j < N_OUT; j++) o[s * N_OUT + j] = output(p, H, &sc, s, j);
        }
    }
    scratch_free(&sc);
    return rc;
}

/* Train models[u] for `epochs` epochs over the points order[order_off[u] ..
 * order_off[u] + epochs * sizes[u]) (epoch e is the slice [e * sizes[u], (e+1) * sizes[u])),
 * in minibatches of bsz. params, exp_avg, exp_avg_sq: [models][n_params], updated in place;
 * steps: each model's Adam step count, updated. x1: [N][14] inputs with a column of ones;
 * y: [N][5]. Returns 0, -1 when H is not a multiple of the vector width, -2 when out of
 * memory. */
int latentim_train_models(float *params, float *exp_avg, float *exp_avg_sq, int64_t *steps,
                          const int64_t *models, int64_t n_models, int64_t n_params,
                          const float *x1, const float *y, const int64_t *orders,
                          const int64_t *order_off, const int64_t *sizes, int epochs, int bsz,
                          int H, double lr, double beta1, double beta2, double eps) {
    if (H % VL != 0 || n_params != (int64_t)N_ROWS * H + N_OUT) return -1;
    Scratch sc;
    int rc = scratch_alloc(&sc, bsz, H, n_params);
    for (int64_t u = 0; rc == 0 && u < n_models; u++) {
        const int64_t mi = models[u], n = sizes[u];
        float *p = params + mi * n_params, *m = exp_avg + mi * n_params;
        float *v = exp_avg_sq + mi * n_params;
        for (int e = 0; e < epochs; e++) {
            for (int64_t start = 0; start < n; start += bsz) {
                const int B = (int)(n - start < bsz ? n - start : bsz);
                const int64_t *rows = orders + order_off[u] + (int64_t)e * n + start;
                forward(p, x1, rows, B, H, &sc);
                output_gradient(p, y, rows, B, H, &sc);
                backward(p, x1, rows, B, H, &sc);
                steps[mi] += 1;
                adam(p, m, v, sc.grad, n_params, steps[mi], lr, beta1, beta2, (float)eps);
            }
        }
    }
    scratch_free(&sc);
    return rc;
}
