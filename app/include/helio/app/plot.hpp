// The one plotting module of helio: figures of stacked panels drawn with cairo onto its SVG
// surface (or an image surface for PNG). A panel has axes with ticks and labels in the units the
// caller states, polylines, filled polygons, markers, horizontal reference lines and a legend.
// The layout measures every text first and reserves room for the title, the tick labels, the
// axis labels and the legend, so nothing is cut off; every item is clipped to its panel's frame
// geometrically (the SVG holds only coordinates inside the frame, not a clip path).
#pragma once

#include <Eigen/Core>

#include <deque>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace helio::mapping {
struct CityMesh;
}
namespace helio::planning {
struct ScenarioWorld;
}

namespace helio::app::plot {

/// sRGB colour, each channel 0..1.
struct Colour {
  double r = 0, g = 0, b = 0;
};

/// The i-th of eight colours that stay apart for colour-blind readers (Okabe and Ito 2008).
Colour palette(std::size_t i);

struct Stroke {
  Colour colour;
  double width_px = 1.5;
  bool dashed = false;
};

enum class Marker { Circle, Square, Cross, Triangle };

/// A legend line: a stroke sample, a filled box or a marker, with its text.
struct LegendEntry {
  std::string label;
  std::optional<Stroke> stroke;
  std::optional<Colour> fill;
  double fill_opacity = 1;
  std::optional<Marker> marker;
  Colour marker_colour;
};

/// Rectangle in data units.
struct Range {
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
};

/// One set of axes. Items added with a non-empty label get one legend entry per distinct label.
class Panel {
 public:
  Panel(std::string x_label, std::string y_label, double height_px);

  /// Fixes the data range (else: the items' bounding box, padded by 4 %).
  void set_range(const Range& range);
  /// Keeps one metre on x as long as one metre on y (maps, top views).
  void set_equal_aspect(bool on) { equal_aspect_ = on; }

  void polyline(std::vector<Eigen::Vector2d> points, const Stroke& stroke,
                const std::string& label = "");
  /// Filled rings drawn as one shape (non-zero winding), optionally outlined.
  void polygons(std::vector<std::vector<Eigen::Vector2d>> rings, const Colour& fill, double opacity,
                std::optional<Stroke> outline, const std::string& label = "");
  void markers(std::vector<Eigen::Vector2d> points, Marker shape, const Colour& colour,
               double size_px, const std::string& label = "");
  /// A horizontal line at y across the panel, its text at the right end inside the frame.
  void hline(double y, const Stroke& stroke, const std::string& text);

  const std::vector<LegendEntry>& legend() const { return legend_; }

 private:
  friend class Figure;
  struct Line {
    std::vector<Eigen::Vector2d> points;
    Stroke stroke;
  };
  struct Fill {
    std::vector<std::vector<Eigen::Vector2d>> rings;
    Colour colour;
    double opacity;
    std::optional<Stroke> outline;
  };
  struct Dots {
    std::vector<Eigen::Vector2d> points;
    Marker shape;
    Colour colour;
    double size_px;
  };
  struct Level {
    double y;
    Stroke stroke;
    std::string text;
  };
  void add_legend(LegendEntry entry);
  Range data_range() const;

  std::string x_label_, y_label_;
  double height_px_;
  std::optional<Range> range_;
  bool equal_aspect_ = false;
  std::vector<Fill> fills_;
  std::vector<Line> lines_;
  std::vector<Dots> dots_;
  std::vector<Level> levels_;
  std::vector<LegendEntry> legend_;
};

/// A titled figure of panels stacked top to bottom, all of one width.
class Figure {
 public:
  /// width_px: the whole picture, legends included.
  explicit Figure(std::string title, double width_px = 960);

  /// Adds a panel of the given frame height (an equal-aspect panel takes the height its data
  /// needs at the frame width, at most height_px). The reference stays valid with the figure.
  Panel& add_panel(const std::string& x_label, const std::string& y_label, double height_px);
  const std::deque<Panel>& panels() const { return panels_; }

  /// The figure as an SVG document (cairo's SVG surface, sizes in px).
  std::string svg() const;
  /// Writes svg() to a file atomically (creates parent directories).
  void write_svg(const std::filesystem::path& file) const;
  /// Renders the figure to a PNG file (cairo image surface, 1 px per layout px).
  void write_png(const std::filesystem::path& file) const;

 private:
  struct Layout;
  Layout layout() const;
  void draw(void* cairo_context, const Layout& layout) const;
  void draw_axes(void* cairo_context, const Layout& layout, std::size_t panel) const;

  std::string title_;
  double width_px_;
  std::deque<Panel> panels_;  ///< A deque: add_panel keeps earlier references valid.
};

// City maps: the top views of `helio plan`, `helio simulate` and `helio sunhours` share one
// layout (x east right, y north up, one metre on x as long as on y), one building drawing and
// one set of marker and reference-line colours.

constexpr double kMapFigureWidthPx = 1200;  ///< A figure with a map: wider for the legend.
constexpr double kMapHeightPx = 620;        ///< Largest frame height of a map panel.
constexpr double kMarkerPx = 9;             ///< Start and goal markers.
inline const Colour kBlack{0, 0, 0};        ///< Start and goal markers.
inline const Colour kGrey{0.5, 0.5, 0.5};   ///< Reference lines (altitude band, distances).
inline const Colour kBuildingFill{0.55, 0.55, 0.58};
inline const Colour kBuildingEdge{0.3, 0.3, 0.33};

/// The world's horizontal bounds as a plot range (x east, y north, m).
Range ground_range(const planning::ScenarioWorld& world);

/// Adds a map panel over `ground` ("x east (m)", "y north (m)", equal aspect).
Panel& map_panel(Figure& fig, const Range& ground, double height_px = kMapHeightPx);

/// Draws a city mesh's roof triangles (|n_z| > 0.2 |n|) projected to the ground into a
/// top-view panel, filled as one shape, legend entry "buildings".
void draw_roofs(Panel& panel, const mapping::CityMesh& mesh);

/// Draws the buildings into a top-view panel, one legend entry "buildings": the prisms of a
/// prism scene, else the city mesh's roof triangles (draw_roofs), so walls and roofs of a
/// building merge into its footprint.
void draw_buildings(Panel& panel, const planning::ScenarioWorld& world);

/// A map panel of the world with its buildings drawn (the first layer of every top view).
Panel& world_map_panel(Figure& fig, const planning::ScenarioWorld& world);

}  // namespace helio::app::plot
