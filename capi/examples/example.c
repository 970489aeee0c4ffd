/* cc example.c -I capi/include -L target/release -luplift -Wl,-rpath,target/release -lm */
#include "uplift.h"
#include <stdio.h>

int main(int argc, char **argv) {
    UpliftStatus status;
    UpliftModel *model = uplift_model_load(argc > 1 ? argv[1] : "munsell.uplift", &status);
    if (model == NULL) {
        fprintf(stderr, "%s\n", uplift_error_message());
        return 1;
    }
    const float rgb[3] = {0.2f, 0.4f, 0.6f};            /* sRGB-encoded, in [0, 1] */
    const float hero[4] = {412.0f, 512.0f, 612.0f, 712.0f};
    float value[4];
    UpliftLookup lookup;                                  /* plain data, on the stack */
    if (uplift_fetch(model, rgb, UPLIFT_SRGB, &lookup) != UPLIFT_OK ||
        uplift_eval_many(&lookup, hero, 4, value) != UPLIFT_OK) {
        fprintf(stderr, "%s\n", uplift_error_message());
        return 1;
    }
    printf("%g %g %g %g (550 nm: %g)\n", value[0], value[1], value[2], value[3],
           uplift_eval(&lookup, 550.0f));
    uplift_model_free(model);
    return 0;
}
