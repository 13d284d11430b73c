/* Replays a recorded throw through tagan's C ABI and compares every
 * command with the one the Rust API gave on the same inputs, bit for bit.
 *
 *   replay RIG_DIR BUNDLE RECORDING
 *
 * The recording (written by tests/c_examples.rs from a simulated throw) is
 * little-endian: "TGNR", u32 version (1), u32 dof, u32 ticks; per tick
 *   f64 t, f64 q[dof],
 *   u32 has_stereo [, f64 t_img, f64 uv_left[2], f64 uv_right[2]],
 *   u32 n_hand, n_hand x (u32 camera, f64 t_img, f64 uv[2]),
 *   the Rust API's output: i32 status, f64 q_cmd[8], f64 qd_cmd[8],
 *   u32 phase, u32 cameras_used, u32 corrected, u32 rejected[5].
 * Exit 0 when every tick matches, 1 on a mismatch, 2 on bad input. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tagan.h"

static int read_exact(FILE *f, void *p, size_t n) { return fread(p, 1, n, f) == n; }

static int read_u32(FILE *f, uint32_t *v) { return read_exact(f, v, sizeof *v); }

static int read_f64s(FILE *f, double *v, size_t n) { return read_exact(f, v, n * sizeof *v); }

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s RIG_DIR BUNDLE RECORDING\n", argv[0]);
        return 2;
    }
    if (tagan_abi_version() != TAGAN_ABI_VERSION) {
        fprintf(stderr, "header and library disagree on the ABI version\n");
        return 2;
    }
    TaganController *h = NULL;
    if (tagan_create(argv[1], argv[2], NULL, &h) != TAGAN_STATUS_OK) {
        fprintf(stderr, "create: %s\n", tagan_last_error());
        return 2;
    }
    FILE *f = fopen(argv[3], "rb");
    char magic[4];
    uint32_t version, dof, ticks;
    if (!f || !read_exact(f, magic, 4) || memcmp(magic, "TGNR", 4) != 0 || !read_u32(f, &version) ||
        version != 1 || !read_u32(f, &dof) || !read_u32(f, &ticks) || dof != tagan_dof(h) ||
        dof > TAGAN_MAX_DOF) {
        fprintf(stderr, "%s: not a recording for this rig\n", argv[3]);
        tagan_free(h);
        return 2;
    }
    uint32_t mismatches = 0, rejected_steps = 0;
    for (uint32_t k = 0; k < ticks; k++) {
        double q[TAGAN_MAX_DOF];
        TaganStereo stereo;
        TaganHand hand[TAGAN_MAX_HAND_ROWS];
        uint32_t has_stereo, n_hand;
        TaganStepInput in;
        int ok = read_f64s(f, &in.t, 1) && read_f64s(f, q, dof) && read_u32(f, &has_stereo);
        if (ok && has_stereo) {
            ok = read_f64s(f, &stereo.t_img, 1) && read_f64s(f, stereo.uv_left, 2) &&
                 read_f64s(f, stereo.uv_right, 2);
        }
        ok = ok && read_u32(f, &n_hand) && n_hand <= TAGAN_MAX_HAND_ROWS;
        for (uint32_t i = 0; ok && i < n_hand; i++) {
            ok = read_u32(f, &hand[i].camera) && read_f64s(f, &hand[i].t_img, 1) &&
                 read_f64s(f, hand[i].uv, 2);
        }
        int32_t want_status;
        double want_q[TAGAN_MAX_DOF], want_qd[TAGAN_MAX_DOF];
        uint32_t want[3], want_rej[5];
        ok = ok && read_exact(f, &want_status, 4) && read_f64s(f, want_q, TAGAN_MAX_DOF) &&
             read_f64s(f, want_qd, TAGAN_MAX_DOF) && read_exact(f, want, sizeof want) &&
             read_exact(f, want_rej, sizeof want_rej);
        if (!ok) {
            fprintf(stderr, "%s: truncated at tick %u\n", argv[3], k);
            fclose(f);
            tagan_free(h);
            return 2;
        }
        in.q = q;
        in.n_q = dof;
        in.stereo = has_stereo ? &stereo : NULL;
        in.hand = n_hand ? hand : NULL;
        in.n_hand = n_hand;
        TaganStepOutput out;
        TaganStatus s = tagan_step(h, &in, &out);
        if (s == TAGAN_STATUS_INPUTS_REJECTED) {
            rejected_steps++;
        }
        uint32_t got_rej[5] = {out.rejected.non_finite, out.rejected.stale, out.rejected.unknown_camera,
                               out.rejected.geometry, out.rejected.inconsistent};
        int same = (int32_t)s == want_status && memcmp(out.q_cmd, want_q, sizeof want_q) == 0 &&
                   memcmp(out.qd_cmd, want_qd, sizeof want_qd) == 0 && (uint32_t)out.phase == want[0] &&
                   out.cameras_used == want[1] && (uint32_t)out.corrected == want[2] &&
                   memcmp(got_rej, want_rej, sizeof got_rej) == 0;
        if (!same) {
            if (mismatches < 5) {
                fprintf(stderr, "tick %u (t %.3f): status %d vs %d, q_cmd[0] %.17g vs %.17g\n", k, in.t, (int)s,
                        want_status, out.q_cmd[0], want_q[0]);
            }
            mismatches++;
        }
    }
    fclose(f);
    printf("replayed %u ticks through the C ABI: %u mismatches, %u steps with inputs rejected\n", ticks,
           mismatches, rejected_steps);
    tagan_free(h);
    return mismatches == 0 ? 0 : 1;
}
