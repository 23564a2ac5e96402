/* The header and the library agree on the version, at compile time and at run time. */
#include <stdio.h>
#include <string.h>

#include "aero.h"

int main(void) {
    char expected[64];
    snprintf(expected, sizeof expected, "%d.%d.%d", AERO_VERSION_MAJOR, AERO_VERSION_MINOR,
             AERO_VERSION_PATCH);
    if (aero_version() != AERO_VERSION_NUMBER) {
        fprintf(stderr, "aero_version() = %u, header AERO_VERSION_NUMBER = %u\n",
                (unsigned)aero_version(), (unsigned)AERO_VERSION_NUMBER);
        return 1;
    }
    if (strcmp(aero_version_string(), expected) != 0) {
        fprintf(stderr, "aero_version_string() = \"%s\", header says %s\n",
                aero_version_string(), expected);
        return 1;
    }
    if (strcmp(aero_last_error(), "") != 0) {
        fprintf(stderr, "aero_last_error() is not empty before any failure\n");
        return 1;
    }
    printf("aero %s (%u)\n", aero_version_string(), (unsigned)aero_version());
    return 0;
}
