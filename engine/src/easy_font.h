// stb_easy_font for the pictures that label themselves (error_plot, hierarchy_picture). The
// header defines everything static, and those files use only a few functions of it, so its
// warnings are silenced here, in one place.
#pragma once

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb_easy_font.h>
#pragma GCC diagnostic pop
