/*
 * asn1c side of bench/peers.sh: decode and encode timing of UPER MessageFrames
 * with the C code asn1c (Debian's 0.9.28, -gen-PER) generates from the
 * project's v2x-codec/asn/*.asn. Hand-written; the generated code it links
 * lives only in the script's temporary build directory.
 *
 * Usage: asn1c_harness SET FILE    (FILE: one hex MessageFrame per line)
 * Prints one JSON object: ns/frame for decode and encode (median and minimum
 * over the timed rounds) and how many frames did not re-encode byte-exactly.
 *
 * Decode does the same work as v2x_codec::decode_frame: uper_decode_complete
 * of the MessageFrame, then of the inner message (by messageId) from the value
 * octets, and frees both. Encode does the same work as encode_frame_into:
 * uper_encode_to_buffer of the inner message, then of a MessageFrame whose
 * value holds those octets.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "MessageFrame.h"
#include "BasicSafetyMessage.h"
#include "QueueWarning.h"
#include "SpeedHarmonization.h"

#define MAX_FRAMES 20000
#define MAX_LEN 2048
#define ROUNDS 11
#define MIN_ROUND_NS 50000000.0 /* 50 ms */

struct frame {
    unsigned char *bytes;
    size_t len;
    long id;
    void *inner; /* pre-decoded, for the encode loop */
};

static struct frame frames[MAX_FRAMES];
static size_t nframes;

static asn_TYPE_descriptor_t *inner_type(long id) {
    switch (id) {
    case 20: return &asn_DEF_BasicSafetyMessage;
    case 248: return &asn_DEF_QueueWarning;
    case 249: return &asn_DEF_SpeedHarmonization;
    default: return NULL;
    }
}

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int hexval(int c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static void load(const char *path) {
    FILE *f = fopen(path, "r");
    if (!f) { perror(path); exit(2); }
    static char line[2 * MAX_LEN + 16];
    while (fgets(line, sizeof line, f)) {
        size_t n = strcspn(line, "\r\n \t");
        if (n == 0) continue;
        if (n % 2 || nframes == MAX_FRAMES) { fprintf(stderr, "bad input line\n"); exit(2); }
        struct frame *fr = &frames[nframes++];
        fr->len = n / 2;
        fr->bytes = malloc(fr->len);
        for (size_t i = 0; i < fr->len; i++) {
            int hi = hexval(line[2 * i]), lo = hexval(line[2 * i + 1]);
            if (hi < 0 || lo < 0) { fprintf(stderr, "bad hex\n"); exit(2); }
            fr->bytes[i] = (unsigned char)(hi << 4 | lo);
        }
    }
    fclose(f);
}

/* Both decode steps; returns the inner message (caller frees) or NULL. */
static void *decode_one(const struct frame *fr, long *id) {
    MessageFrame_t *mf = NULL;
    asn_dec_rval_t r = uper_decode_complete(NULL, &asn_DEF_MessageFrame, (void **)&mf,
                                            fr->bytes, fr->len);
    if (r.code != RC_OK) { ASN_STRUCT_FREE(asn_DEF_MessageFrame, mf); return NULL; }
    asn_TYPE_descriptor_t *td = inner_type(mf->messageId);
    void *inner = NULL;
    if (td) {
        r = uper_decode_complete(NULL, td, &inner, mf->value.buf, (size_t)mf->value.size);
        if (r.code != RC_OK) { ASN_STRUCT_FREE(*td, inner); inner = NULL; }
    }
    *id = mf->messageId;
    ASN_STRUCT_FREE(asn_DEF_MessageFrame, mf);
    return inner;
}

/* Both encode steps into out; returns the frame length in octets or -1. */
static long encode_one(const struct frame *fr, unsigned char *out, size_t cap) {
    static unsigned char value[MAX_LEN];
    asn_TYPE_descriptor_t *td = inner_type(fr->id);
    asn_enc_rval_t e = uper_encode_to_buffer(td, fr->inner, value, sizeof value);
    if (e.encoded < 0) return -1;
    MessageFrame_t mf;
    memset(&mf, 0, sizeof mf);
    mf.messageId = fr->id;
    mf.value.buf = value;
    mf.value.size = (int)((e.encoded + 7) / 8);
    e = uper_encode_to_buffer(&asn_DEF_MessageFrame, &mf, out, cap);
    if (e.encoded < 0) return -1;
    return (long)((e.encoded + 7) / 8);
}

static volatile long sink;

static double round_decode(long reps) {
    double t0 = now_ns();
    for (long k = 0; k < reps; k++) {
        for (size_t i = 0; i < nframes; i++) {
            long id;
            void *inner = decode_one(&frames[i], &id);
            sink += (long)(inner != NULL);
            ASN_STRUCT_FREE(*inner_type(id), inner);
        }
    }
    return (now_ns() - t0) / (double)(reps * (long)nframes);
}

static double round_encode(long reps) {
    static unsigned char out[MAX_LEN];
    double t0 = now_ns();
    for (long k = 0; k < reps; k++) {
        for (size_t i = 0; i < nframes; i++) {
            sink += encode_one(&frames[i], out, sizeof out);
        }
    }
    return (now_ns() - t0) / (double)(reps * (long)nframes);
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Calibrates repetitions to at least MIN_ROUND_NS per round, then returns the
 * median of ROUNDS rounds (and the minimum in *min). */
static double measure(double (*round)(long), double *min) {
    long reps = 1;
    while (round(reps) * (double)(reps * (long)nframes) < MIN_ROUND_NS) reps *= 2;
    double t[ROUNDS];
    for (int r = 0; r < ROUNDS; r++) t[r] = round(reps);
    qsort(t, ROUNDS, sizeof t[0], cmp);
    *min = t[0];
    return t[ROUNDS / 2];
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: %s SET FILE\n", argv[0]); return 2; }
    load(argv[2]);
    if (nframes == 0) { fprintf(stderr, "no frames\n"); return 2; }
    size_t mismatches = 0, failed = 0;
    for (size_t i = 0; i < nframes; i++) {
        frames[i].inner = decode_one(&frames[i], &frames[i].id);
        if (!frames[i].inner) { failed++; continue; }
        unsigned char out[MAX_LEN];
        long n = encode_one(&frames[i], out, sizeof out);
        if (n != (long)frames[i].len || memcmp(out, frames[i].bytes, frames[i].len) != 0)
            mismatches++;
    }
    if (failed) { fprintf(stderr, "%zu frames did not decode\n", failed); return 1; }
    double dmin, emin;
    double d = measure(round_decode, &dmin);
    double e = measure(round_encode, &emin);
    printf("{\"impl\": \"asn1c\", \"set\": \"%s\", \"frames\": %zu, \"decode_ns\": %.1f, "
           "\"decode_ns_min\": %.1f, \"encode_ns\": %.1f, \"encode_ns_min\": %.1f, "
           "\"reencode_mismatches\": %zu}\n",
           argv[1], nframes, d, dmin, e, emin, mismatches);
    return 0;
}
