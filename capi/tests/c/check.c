/* The C test program of the uplift C library: compiled with the system cc and run by
 * capi/tests/c_program.rs. Argument: a directory holding model.uplift (a full model),
 * scene.uplift (a scene model fitted with --outside error) and corrupt.uplift (a damaged file).
 * Further arguments: the 8-bit sRGB of constraint 0 (a snapped texel, an owned spectrum).
 * Prints "grid|many <case> <i> <v>" and "hit <case> <constraint> <modelled>" lines for the Rust side to compare, and exits non-zero with a
 * message on the first failed check. */
#include "uplift.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0;

#define CHECK(cond, ...)                                                                          \
    do {                                                                                          \
        if (!(cond)) {                                                                            \
            fprintf(stderr, "check failed at line %d: ", __LINE__);                               \
            fprintf(stderr, __VA_ARGS__);                                                         \
            fprintf(stderr, " (message: %s)\n", uplift_error_message());                          \
            failures++;                                                                           \
        }                                                                                         \
    } while (0)

static char *join(const char *dir, const char *name) {
    size_t n = strlen(dir) + strlen(name) + 2;
    char *p = malloc(n);
    snprintf(p, n, "%s/%s", dir, name);
    return p;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: check DIR R8 G8 B8\n");
        return 2;
    }
    char *model_path = join(argv[1], "model.uplift");
    char *scene_path = join(argv[1], "scene.uplift");
    char *corrupt_path = join(argv[1], "corrupt.uplift");
    char *missing_path = join(argv[1], "missing.uplift");

    UpliftStatus status = UPLIFT_INTERNAL;
    UpliftModel *model = uplift_model_load(model_path, &status);
    CHECK(model != NULL && status == UPLIFT_OK, "loading %s: status %d", model_path, status);
    if (model == NULL) return 1;

    /* Values: printed for the Rust side, which computes the same through its API. */
    float rgb[][3] = {{0.2f, 0.4f, 0.6f}, {0.9f, 0.1f, 0.05f}, {0.0f, 0.0f, 0.0f},
                      {1.0f, 1.0f, 1.0f}, {0.5f, 0.5f, 0.5f}, {64.0f, 128.0f, 255.0f},
                      {0.0f, 0.0f, 0.0f}};
    for (int a = 0; a < 3; a++) rgb[6][a] = (float)atoi(argv[2 + a]);
    const UpliftEncoding enc[] = {UPLIFT_LINEAR, UPLIFT_SRGB,  UPLIFT_LINEAR, UPLIFT_SRGB,
                                  UPLIFT_SRGB,   UPLIFT_SRGB8, UPLIFT_SRGB8};
    const float lambda[] = {380.0f, 412.5f, 550.0f, 633.3f, 780.0f, 300.0f, 900.0f};
    const size_t n_lambda = sizeof lambda / sizeof lambda[0];
    for (int c = 0; c < 7; c++) {
        UpliftLookup lookup;
        status = uplift_fetch(model, rgb[c], enc[c], &lookup);
        CHECK(status == UPLIFT_OK, "fetch case %d: status %d", c, status);
        float grid[UPLIFT_SAMPLES], many[7];
        CHECK(uplift_eval_grid(&lookup, grid) == UPLIFT_OK, "eval_grid case %d", c);
        CHECK(uplift_eval_many(&lookup, lambda, n_lambda, many) == UPLIFT_OK, "eval_many %d", c);
        for (int i = 0; i < UPLIFT_SAMPLES; i++) printf("grid %d %d %.9g\n", c, i, grid[i]);
        for (size_t i = 0; i < n_lambda; i++) {
            printf("many %d %zu %.9g\n", c, i, many[i]);
            float one = uplift_eval(&lookup, lambda[i]);
            CHECK(one == many[i], "eval %d %zu: %g vs %g", c, i, one, many[i]);
        }
        printf("hit %d %d %d %d\n", c, lookup.constraint, lookup.modelled, lookup.owned);
    }

    UpliftLookup lookup;
    CHECK(uplift_fetch(model, rgb[0], UPLIFT_LINEAR, &lookup) == UPLIFT_OK, "fetch");

    /* Bad input: NaN, out of range, bad encoding, non-integer srgb8, NULLs. */
    const float nan_rgb[3] = {NAN, 0.5f, 0.5f};
    CHECK(uplift_fetch(model, nan_rgb, UPLIFT_LINEAR, &lookup) == UPLIFT_BAD_RGB, "NaN rgb");
    CHECK(strstr(uplift_error_message(), "channel r") != NULL, "NaN message names r");
    const float inf_rgb[3] = {0.5f, INFINITY, 0.5f};
    CHECK(uplift_fetch(model, inf_rgb, UPLIFT_SRGB, &lookup) == UPLIFT_BAD_RGB, "inf rgb");
    const float big[3] = {0.5f, 0.5f, 1.5f};
    CHECK(uplift_fetch(model, big, UPLIFT_SRGB, &lookup) == UPLIFT_BAD_RGB, "1.5");
    CHECK(strcmp(uplift_error_message(), "channel b = 1.5 lies outside [0, 1]") == 0,
          "out-of-range message");
    const float frac8[3] = {1.5f, 2.0f, 3.0f};
    CHECK(uplift_fetch(model, frac8, UPLIFT_SRGB8, &lookup) == UPLIFT_BAD_RGB, "srgb8 1.5");
    CHECK(uplift_fetch(model, rgb[0], 7, &lookup) == UPLIFT_BAD_ENCODING, "encoding 7");
    CHECK(uplift_fetch(NULL, rgb[0], UPLIFT_LINEAR, &lookup) == UPLIFT_NULL_ARGUMENT, "NULL m");
    CHECK(uplift_fetch(model, NULL, UPLIFT_LINEAR, &lookup) == UPLIFT_NULL_ARGUMENT, "NULL rgb");
    CHECK(uplift_fetch(model, rgb[0], UPLIFT_LINEAR, NULL) == UPLIFT_NULL_ARGUMENT, "NULL out");
    CHECK(isnan(uplift_eval(NULL, 500.0f)), "eval NULL is NaN");
    float grid[UPLIFT_SAMPLES];
    CHECK(uplift_eval_grid(NULL, grid) == UPLIFT_NULL_ARGUMENT, "eval_grid NULL lookup");
    CHECK(uplift_eval_grid(&lookup, NULL) == UPLIFT_NULL_ARGUMENT, "eval_grid NULL out");
    CHECK(uplift_eval_many(&lookup, NULL, 3, grid) == UPLIFT_NULL_ARGUMENT, "eval_many NULL");
    CHECK(uplift_eval_many(&lookup, NULL, 0, NULL) == UPLIFT_OK, "eval_many of nothing");
    CHECK(isnan(uplift_eval(&lookup, NAN)), "NaN wavelength gives NaN");
    /* A damaged lookup is refused, not read out of bounds. */
    UpliftLookup damaged = lookup;
    damaged.corners[3] = 0xFFFFFFFFu;
    CHECK(uplift_eval_grid(&damaged, grid) == UPLIFT_BAD_LOOKUP, "damaged lookup");
    CHECK(isnan(uplift_eval(&damaged, 500.0f)), "damaged lookup eval is NaN");

    /* Bad files. */
    status = UPLIFT_OK;
    CHECK(uplift_model_load(missing_path, &status) == NULL && status == UPLIFT_IO, "missing: %d",
          status);
    CHECK(strstr(uplift_error_message(), "missing.uplift") != NULL, "missing names the path");
    status = UPLIFT_OK;
    CHECK(uplift_model_load(corrupt_path, &status) == NULL && status == UPLIFT_BAD_FILE,
          "corrupt: %d", status);
    CHECK(strstr(uplift_error_message(), "checksum") != NULL, "corrupt says checksum");
    status = UPLIFT_OK;
    CHECK(uplift_model_load(NULL, &status) == NULL && status == UPLIFT_NULL_ARGUMENT, "NULL path");
    CHECK(uplift_model_load(missing_path, NULL) == NULL, "NULL status is allowed");
    uplift_model_free(NULL);

    /* A scene model fitted with --outside error: far colours are UPLIFT_UNMODELLED. */
    UpliftModel *scene = uplift_model_load(scene_path, &status);
    CHECK(scene != NULL, "loading the scene model: %d", status);
    if (scene != NULL) {
        const float far[3] = {0.95f, 0.95f, 0.05f};
        CHECK(uplift_fetch(scene, far, UPLIFT_LINEAR, &lookup) == UPLIFT_UNMODELLED, "far");
        CHECK(strstr(uplift_error_message(), "outside the region") != NULL, "far message");
        uplift_model_free(scene);
    }

    printf("constraints %zu\n", uplift_model_constraint_count(model));
    uplift_model_free(model);
    free(model_path);
    free(scene_path);
    free(corrupt_path);
    free(missing_path);
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("ok\n");
    return 0;
}
