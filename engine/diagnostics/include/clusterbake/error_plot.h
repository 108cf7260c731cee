// A log-log plot of error against time (`clusterbake report`): one polyline with markers per
// series, decade grid lines with tick labels, axis labels and a legend, drawn into an RGB image
// (stb_easy_font for the text) so the report needs no plotting library.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "clusterbake/image.h"
#include "clusterbake/status.h"

namespace clusterbake {

struct PlotPoint {
    double x = 0.0;  // e.g. seconds
    double y = 0.0;  // e.g. relative RMS error
};

struct PlotSeries {
    std::string name;               // the legend's text
    std::vector<PlotPoint> points;  // joined in this order; points with x or y <= 0 or not
                                    // finite cannot sit on a log axis and are skipped
    Rgb8 color;
};

struct ErrorPlotOptions {
    // Image size in pixels. Range [200, 8192] each. Defaults 800 x 600.
    int width = 800;
    int height = 600;
    std::string title;                          // above the plot; empty: none
    std::string x_label = "seconds";
    std::string y_label = "relative RMS error";

    // kInvalidInput naming the first field out of range.
    Status validate() const;
};

// The plot. The axes span whole decades around every drawable point (one decade on either side
// of a single value); with no drawable point at all, the axes show 0.01 .. 1 and the legend
// still lists the series. kInvalidInput for bad options.
Expected<ImageRgb8> draw_error_plot(std::span<const PlotSeries> series,
                                    const ErrorPlotOptions& options = {});

}  // namespace clusterbake
