#include "helio/app/plot.hpp"

#include "helio/mapping/city_model.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/planning/scenario.hpp"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>
#include <numbers>

namespace helio::app::plot {
namespace {

// Layout sizes, px.
constexpr double kPad = 10;
constexpr double kFontPx = 12;
constexpr double kTitleFontPx = 15;
constexpr double kTickLengthPx = 5;
constexpr double kLegendRowPx = 18;
constexpr double kLegendSamplePx = 26;
constexpr double kPanelGapPx = 14;
constexpr double kMinTickSpacingXPx = 90;
constexpr double kMinTickSpacingYPx = 45;
constexpr double kAutoPadding = 0.04;  ///< Fraction of the data span added on each side.

using Ctx = cairo_t*;

struct CairoDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
using ContextPtr = std::unique_ptr<cairo_t, CairoDeleter>;
using SurfacePtr = std::unique_ptr<cairo_surface_t, CairoDeleter>;

void set_font(Ctx c, double size_px) {
  cairo_select_font_face(c, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(c, size_px);
}

double text_width(Ctx c, const std::string& s) {
  cairo_text_extents_t e;
  cairo_text_extents(c, s.c_str(), &e);
  return e.x_advance;
}

/// Evenly spaced "round" values (1, 2 or 5 times a power of ten) inside [lo, hi].
std::vector<double> ticks(double lo, double hi, double frame_px, double min_spacing_px) {
  const double wanted = std::max(2.0, std::floor(frame_px / min_spacing_px));
  const double raw = (hi - lo) / wanted;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / mag;
  const double step = (norm < 1.5 ? 1 : norm < 3 ? 2 : norm < 7 ? 5 : 10) * mag;
  std::vector<double> out;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step)
    out.push_back(std::abs(v) < 1e-9 * step ? 0.0 : v);
  return out;
}

std::string tick_label(double v, double step) {
  const int decimals = std::max(0, int(-std::floor(std::log10(step) + 1e-9)));
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

std::vector<std::string> tick_labels(const std::vector<double>& t) {
  const double step = t.size() > 1 ? t[1] - t[0] : 1.0;
  std::vector<std::string> out;
  for (double v : t) out.push_back(tick_label(v, step));
  return out;
}

struct Frame {
  double x = 0, y = 0, w = 0, h = 0;
  bool contains(const Eigen::Vector2d& p) const {
    return p.x() >= x && p.x() <= x + w && p.y() >= y && p.y() <= y + h;
  }
};

/// Data to pixels, y up.
struct Mapping {
  Range r;
  Frame f;
  Eigen::Vector2d operator()(const Eigen::Vector2d& p) const {
    return {f.x + (p.x() - r.x0) / (r.x1 - r.x0) * f.w,
            f.y + f.h - (p.y() - r.y0) / (r.y1 - r.y0) * f.h};
  }
};

/// Liang-Barsky: clips segment a-b to the frame; false when nothing is left.
bool clip_segment(const Frame& f, Eigen::Vector2d& a, Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  double t0 = 0, t1 = 1;
  const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double q[4] = {a.x() - f.x, f.x + f.w - a.x(), a.y() - f.y, f.y + f.h - a.y()};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0) {
      if (q[i] < 0) return false;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0)
      t0 = std::max(t0, t);
    else
      t1 = std::min(t1, t);
    if (t0 > t1) return false;
  }
  const Eigen::Vector2d a0 = a;
  a = a0 + t0 * d;
  b = a0 + t1 * d;
  return true;
}

/// The pixel polyline cut into the runs that lie inside the frame.
std::vector<std::vector<Eigen::Vector2d>> clip_polyline(const Frame& f,
                                                        const std::vector<Eigen::Vector2d>& px) {
  std::vector<std::vector<Eigen::Vector2d>> runs;
  if (px.size() == 1 && f.contains(px[0])) runs.push_back(px);
  for (std::size_t i = 1; i < px.size(); ++i) {
    Eigen::Vector2d a = px[i - 1], b = px[i];
    if (!clip_segment(f, a, b)) continue;
    if (runs.empty() || (runs.back().back() - a).norm() > 1e-9) runs.push_back({a});
    runs.back().push_back(b);
  }
  return runs;
}

/// Sutherland-Hodgman: the ring clipped to the frame (a convex clip window).
std::vector<Eigen::Vector2d> clip_ring(const Frame& f, std::vector<Eigen::Vector2d> ring) {
  // Each edge: inside test and intersection along one axis.
  for (int edge = 0; edge < 4 && !ring.empty(); ++edge) {
    const int axis = edge / 2;
    const double bound = axis == 0 ? (edge == 0 ? f.x : f.x + f.w) : (edge == 2 ? f.y : f.y + f.h);
    const bool keep_greater = edge % 2 == 0;
    auto inside = [&](const Eigen::Vector2d& p) {
      return keep_greater ? p[axis] >= bound : p[axis] <= bound;
    };
    std::vector<Eigen::Vector2d> out;
    for (std::size_t i = 0; i < ring.size(); ++i) {
      const Eigen::Vector2d& cur = ring[i];
      const Eigen::Vector2d& prev = ring[(i + ring.size() - 1) % ring.size()];
      if (inside(cur) != inside(prev)) {
        const double t = (bound - prev[axis]) / (cur[axis] - prev[axis]);
        out.push_back(prev + t * (cur - prev));
      }
      if (inside(cur)) out.push_back(cur);
    }
    ring = std::move(out);
  }
  return ring;
}

void set_colour(Ctx c, const Colour& k, double alpha = 1) {
  cairo_set_source_rgba(c, k.r, k.g, k.b, alpha);
}

void set_stroke(Ctx c, const Stroke& s) {
  set_colour(c, s.colour);
  cairo_set_line_width(c, s.width_px);
  cairo_set_line_join(c, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(c, CAIRO_LINE_CAP_BUTT);
  const double dash[2] = {4 * s.width_px, 2.5 * s.width_px};
  cairo_set_dash(c, dash, s.dashed ? 2 : 0, 0);
}

void draw_marker(Ctx c, const Eigen::Vector2d& p, Marker m, const Colour& k, double size) {
  const double r = size / 2;
  set_colour(c, k);
  cairo_set_dash(c, nullptr, 0, 0);
  cairo_new_path(c);
  switch (m) {
    case Marker::Circle:
      cairo_arc(c, p.x(), p.y(), r, 0, 2 * std::numbers::pi);
      cairo_fill(c);
      break;
    case Marker::Square:
      cairo_rectangle(c, p.x() - r, p.y() - r, size, size);
      cairo_fill(c);
      break;
    case Marker::Triangle:
      cairo_move_to(c, p.x(), p.y() - r);
      cairo_line_to(c, p.x() + r, p.y() + r);
      cairo_line_to(c, p.x() - r, p.y() + r);
      cairo_close_path(c);
      cairo_fill(c);
      break;
    case Marker::Cross:
      cairo_set_line_width(c, std::max(1.5, size / 4));
      cairo_move_to(c, p.x() - r, p.y() - r);
      cairo_line_to(c, p.x() + r, p.y() + r);
      cairo_move_to(c, p.x() + r, p.y() - r);
      cairo_line_to(c, p.x() - r, p.y() + r);
      cairo_stroke(c);
      break;
  }
}

void show_text(Ctx c, double x, double y, const std::string& s,
               double align /*0 left .. 1 right*/) {
  cairo_move_to(c, x - align * text_width(c, s), y);
  cairo_show_text(c, s.c_str());
}

}  // namespace

Colour palette(std::size_t i) {
  // Okabe-Ito: vermillion, blue, bluish green, reddish purple, orange, sky blue, yellow, black.
  static const Colour k[] = {{0.835, 0.369, 0.0},   {0.0, 0.447, 0.698}, {0.0, 0.62, 0.451},
                             {0.8, 0.475, 0.655},   {0.902, 0.624, 0.0}, {0.337, 0.706, 0.914},
                             {0.941, 0.894, 0.259}, {0.0, 0.0, 0.0}};
  return k[i % 8];
}

Panel::Panel(std::string x_label, std::string y_label, double height_px)
    : x_label_(std::move(x_label)), y_label_(std::move(y_label)), height_px_(height_px) {
  if (!(height_px > 0)) throw RangeError("plot::Panel: height_px must be positive");
}

void Panel::set_range(const Range& r) {
  if (!(r.x1 > r.x0) || !(r.y1 > r.y0))
    throw RangeError("plot::Panel::set_range: empty range (x0 < x1 and y0 < y1 needed)");
  range_ = r;
}

void Panel::add_legend(LegendEntry e) {
  if (e.label.empty()) return;
  for (const auto& l : legend_)
    if (l.label == e.label) return;
  legend_.push_back(std::move(e));
}

void Panel::polyline(std::vector<Eigen::Vector2d> points, const Stroke& stroke,
                     const std::string& label) {
  LegendEntry e;
  e.label = label;
  e.stroke = stroke;
  add_legend(std::move(e));
  lines_.push_back({std::move(points), stroke});
}

void Panel::polygons(std::vector<std::vector<Eigen::Vector2d>> rings, const Colour& fill,
                     double opacity, std::optional<Stroke> outline, const std::string& label) {
  LegendEntry e;
  e.label = label;
  e.stroke = outline;
  e.fill = fill;
  e.fill_opacity = opacity;
  add_legend(std::move(e));
  fills_.push_back({std::move(rings), fill, opacity, outline});
}

void Panel::markers(std::vector<Eigen::Vector2d> points, Marker shape, const Colour& colour,
                    double size_px, const std::string& label) {
  LegendEntry e;
  e.label = label;
  e.marker = shape;
  e.marker_colour = colour;
  add_legend(std::move(e));
  dots_.push_back({std::move(points), shape, colour, size_px});
}

void Panel::hline(double y, const Stroke& stroke, const std::string& text) {
  levels_.push_back({y, stroke, text});
}

Range Panel::data_range() const {
  if (range_) return *range_;
  const double inf = std::numeric_limits<double>::infinity();
  Range r{inf, -inf, inf, -inf};
  auto add = [&](const Eigen::Vector2d& p) {
    if (!p.allFinite()) return;
    r.x0 = std::min(r.x0, p.x()), r.x1 = std::max(r.x1, p.x());
    r.y0 = std::min(r.y0, p.y()), r.y1 = std::max(r.y1, p.y());
  };
  for (const auto& l : lines_)
    for (const auto& p : l.points) add(p);
  for (const auto& f : fills_)
    for (const auto& ring : f.rings)
      for (const auto& p : ring) add(p);
  for (const auto& d : dots_)
    for (const auto& p : d.points) add(p);
  if (!(r.x1 >= r.x0)) r.x0 = 0, r.x1 = 1;
  for (const auto& l : levels_)
    if (std::isfinite(l.y)) r.y0 = std::min(r.y0, l.y), r.y1 = std::max(r.y1, l.y);
  if (!(r.y1 >= r.y0)) r.y0 = 0, r.y1 = 1;
  auto widen = [](double& lo, double& hi) {
    const double span = hi - lo > 0 ? hi - lo : std::max(1.0, std::abs(lo));
    lo -= kAutoPadding * span;
    hi += kAutoPadding * span;
  };
  widen(r.x0, r.x1);
  widen(r.y0, r.y1);
  return r;
}

Figure::Figure(std::string title, double width_px) : title_(std::move(title)), width_px_(width_px) {
  if (!(width_px > 200)) throw RangeError("plot::Figure: width_px must exceed 200");
}

Panel& Figure::add_panel(const std::string& x_label, const std::string& y_label, double height_px) {
  panels_.emplace_back(x_label, y_label, height_px);
  return panels_.back();
}

struct Figure::Layout {
  double width = 0, height = 0, left = 0, legend_x = 0;
  std::vector<Frame> frames;
  std::vector<Range> ranges;
};

Figure::Layout Figure::layout() const {
  SurfacePtr probe(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, 1, 1));
  ContextPtr c(cairo_create(probe.get()));
  set_font(c.get(), kFontPx);
  Layout L;
  L.width = width_px_;
  double legend_w = 0, tick_w = 0;
  for (const auto& p : panels_) {
    for (const auto& e : p.legend_)
      legend_w = std::max(legend_w, kLegendSamplePx + 6 + text_width(c.get(), e.label));
    const Range r = p.data_range();
    for (const auto& s : tick_labels(ticks(r.y0, r.y1, p.height_px_, kMinTickSpacingYPx)))
      tick_w = std::max(tick_w, text_width(c.get(), s));
  }
  L.left = kPad + kFontPx + kPad + tick_w + kTickLengthPx + 4;
  const double right = legend_w > 0 ? legend_w + 3 * kPad : 2 * kPad;
  const double frame_w = width_px_ - L.left - right;
  if (frame_w < 100) throw RangeError("plot::Figure: legend too wide for " + title_);
  L.legend_x = L.left + frame_w + 2 * kPad;
  double y = kPad + kTitleFontPx + kPad;
  for (const auto& p : panels_) {
    const Range r = p.data_range();
    Frame f{L.left, y, frame_w, p.height_px_};
    if (p.equal_aspect_) {
      const double aspect = (r.y1 - r.y0) / (r.x1 - r.x0);
      f.h = std::min(p.height_px_, frame_w * aspect);
      f.w = f.h / aspect;
    }
    const double legend_h = double(p.legend_.size()) * kLegendRowPx;
    L.frames.push_back(f);
    L.ranges.push_back(r);
    // Below the frame: tick labels, then the x label.
    y += std::max(f.h, legend_h) + kTickLengthPx + 2 * kFontPx + 2 * kPad + kPanelGapPx;
  }
  L.height = y;
  return L;
}

void Figure::draw(void* ctx, const Layout& L) const {
  Ctx c = static_cast<Ctx>(ctx);
  cairo_set_source_rgb(c, 1, 1, 1);
  cairo_paint(c);
  cairo_set_source_rgb(c, 0, 0, 0);
  set_font(c, kTitleFontPx);
  show_text(c, L.width / 2, kPad + kTitleFontPx, title_, 0.5);
  for (std::size_t k = 0; k < panels_.size(); ++k) {
    const Panel& p = panels_[k];
    const Frame& f = L.frames[k];
    const Mapping map{L.ranges[k], f};
    auto to_px = [&](const std::vector<Eigen::Vector2d>& pts) {
      std::vector<Eigen::Vector2d> out;
      for (const auto& q : pts)
        if (q.allFinite()) out.push_back(map(q));
      return out;
    };
    for (const auto& fill : p.fills_) {
      cairo_new_path(c);
      for (const auto& ring : fill.rings) {
        const auto clipped = clip_ring(f, to_px(ring));
        if (clipped.size() < 3) continue;
        cairo_move_to(c, clipped[0].x(), clipped[0].y());
        for (std::size_t i = 1; i < clipped.size(); ++i)
          cairo_line_to(c, clipped[i].x(), clipped[i].y());
        cairo_close_path(c);
      }
      cairo_set_fill_rule(c, CAIRO_FILL_RULE_WINDING);
      set_colour(c, fill.colour, fill.opacity);
      if (fill.outline) {
        cairo_fill_preserve(c);
        set_stroke(c, *fill.outline);
        cairo_stroke(c);
      } else {
        cairo_fill(c);
      }
    }
    for (const auto& line : p.lines_) {
      cairo_new_path(c);
      for (const auto& run : clip_polyline(f, to_px(line.points))) {
        cairo_move_to(c, run[0].x(), run[0].y());
        for (std::size_t i = 1; i < run.size(); ++i) cairo_line_to(c, run[i].x(), run[i].y());
      }
      set_stroke(c, line.stroke);
      cairo_stroke(c);
    }
    for (const auto& d : p.dots_)
      for (const auto& q : to_px(d.points))
        if (f.contains(q)) draw_marker(c, q, d.shape, d.colour, d.size_px);
    set_font(c, kFontPx);
    for (const auto& l : p.levels_) {
      const double yy = map({0, l.y}).y();
      if (!(yy >= f.y && yy <= f.y + f.h)) continue;
      cairo_new_path(c);
      cairo_move_to(c, f.x, yy);
      cairo_line_to(c, f.x + f.w, yy);
      set_stroke(c, l.stroke);
      cairo_stroke(c);
      const double ty = yy - 3 < f.y + kFontPx ? yy + kFontPx + 2 : yy - 3;
      show_text(c, f.x + f.w - 4, ty, l.text, 1);
    }
    draw_axes(c, L, k);
  }
}

void Figure::draw_axes(void* ctx, const Layout& L, std::size_t k) const {
  Ctx c = static_cast<Ctx>(ctx);
  const Panel& p = panels_[k];
  const Frame& f = L.frames[k];
  const Range& r = L.ranges[k];
  const Mapping map{r, f};
  cairo_set_dash(c, nullptr, 0, 0);
  cairo_set_source_rgb(c, 0, 0, 0);
  cairo_set_line_width(c, 1);
  cairo_new_path(c);
  cairo_rectangle(c, f.x, f.y, f.w, f.h);
  cairo_stroke(c);
  set_font(c, kFontPx);
  const auto xt = ticks(r.x0, r.x1, f.w, kMinTickSpacingXPx);
  const auto xl = tick_labels(xt);
  for (std::size_t i = 0; i < xt.size(); ++i) {
    const double x = map({xt[i], r.y0}).x();
    cairo_move_to(c, x, f.y + f.h);
    cairo_line_to(c, x, f.y + f.h + kTickLengthPx);
    cairo_stroke(c);
    show_text(c, x, f.y + f.h + kTickLengthPx + kFontPx + 2, xl[i], 0.5);
  }
  const auto yt = ticks(r.y0, r.y1, f.h, kMinTickSpacingYPx);
  const auto yl = tick_labels(yt);
  for (std::size_t i = 0; i < yt.size(); ++i) {
    const double y = map({r.x0, yt[i]}).y();
    cairo_move_to(c, f.x - kTickLengthPx, y);
    cairo_line_to(c, f.x, y);
    cairo_stroke(c);
    show_text(c, f.x - kTickLengthPx - 3, y + kFontPx / 3, yl[i], 1);
  }
  show_text(c, f.x + f.w / 2, f.y + f.h + kTickLengthPx + 2 * kFontPx + kPad, p.x_label_, 0.5);
  cairo_save(c);
  cairo_move_to(c, kPad + kFontPx, f.y + f.h / 2 + text_width(c, p.y_label_) / 2);
  cairo_rotate(c, -std::numbers::pi / 2);
  cairo_show_text(c, p.y_label_.c_str());
  cairo_restore(c);
  // Legend: right of the frame, its width reserved by layout().
  double y = f.y + kLegendRowPx / 2;
  for (const auto& e : p.legend_) {
    const double x0 = L.legend_x;
    if (e.fill) {
      set_colour(c, *e.fill, e.fill_opacity);
      cairo_rectangle(c, x0, y - 6, kLegendSamplePx, 12);
      cairo_fill(c);
    }
    if (e.stroke) {
      set_stroke(c, *e.stroke);
      cairo_move_to(c, x0, y);
      cairo_line_to(c, x0 + kLegendSamplePx, y);
      cairo_stroke(c);
    }
    if (e.marker) draw_marker(c, {x0 + kLegendSamplePx / 2, y}, *e.marker, e.marker_colour, 9);
    cairo_set_source_rgb(c, 0, 0, 0);
    show_text(c, x0 + kLegendSamplePx + 6, y + kFontPx / 3, e.label, 0);
    y += kLegendRowPx;
  }
}

namespace {
cairo_status_t append_to_string(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}
}  // namespace

std::string Figure::svg() const {
  const Layout L = layout();
  std::string out;
  {
    SurfacePtr s(cairo_svg_surface_create_for_stream(append_to_string, &out, L.width, L.height));
    cairo_svg_surface_set_document_unit(s.get(), CAIRO_SVG_UNIT_PX);
    ContextPtr c(cairo_create(s.get()));
    draw(c.get(), L);
    c.reset();
    cairo_surface_finish(s.get());
    if (cairo_surface_status(s.get()) != CAIRO_STATUS_SUCCESS)
      throw InputError("plot: cairo SVG surface failed for " + title_);
  }
  return out;
}

void Figure::write_svg(const std::filesystem::path& file) const {
  const std::string text = svg();
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out) throw InputError(file.string() + ": cannot write");
  });
}

void Figure::write_png(const std::filesystem::path& file) const {
  const Layout L = layout();
  SurfacePtr s(cairo_image_surface_create(CAIRO_FORMAT_RGB24, int(std::ceil(L.width)),
                                          int(std::ceil(L.height))));
  ContextPtr c(cairo_create(s.get()));
  draw(c.get(), L);
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    if (cairo_surface_write_to_png(s.get(), tmp.c_str()) != CAIRO_STATUS_SUCCESS)
      throw InputError(file.string() + ": cannot write PNG");
  });
}

Range ground_range(const planning::ScenarioWorld& world) {
  const auto b = world.env->bounds();
  return {b.min().x(), b.max().x(), b.min().y(), b.max().y()};
}

Panel& map_panel(Figure& fig, const Range& ground, double height_px) {
  Panel& p = fig.add_panel("x east (m)", "y north (m)", height_px);
  p.set_range(ground);
  p.set_equal_aspect(true);
  return p;
}

void draw_roofs(Panel& panel, const mapping::CityMesh& m) {
  std::vector<std::vector<Eigen::Vector2d>> rings;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d& a = m.vertices[t[0]];
    const Eigen::Vector3d& b = m.vertices[t[1]];
    const Eigen::Vector3d& c = m.vertices[t[2]];
    if (!mapping::is_roof_like(a, b, c)) continue;
    const Eigen::Vector3d n = (b - a).cross(c - a);
    // Counter-clockwise on the ground, so that the non-zero fill merges the triangles.
    if (n.z() > 0)
      rings.push_back({a.head<2>(), b.head<2>(), c.head<2>()});
    else
      rings.push_back({a.head<2>(), c.head<2>(), b.head<2>()});
  }
  if (!rings.empty())
    panel.polygons(std::move(rings), kBuildingFill, 1.0, std::nullopt, "buildings");
}

void draw_buildings(Panel& panel, const planning::ScenarioWorld& world) {
  if (world.prisms) {
    std::vector<std::vector<Eigen::Vector2d>> rings;
    for (const auto& p : world.prisms->prisms)
      rings.push_back({{p.min().x(), p.min().y()},
                       {p.max().x(), p.min().y()},
                       {p.max().x(), p.max().y()},
                       {p.min().x(), p.max().y()}});
    if (!rings.empty())
      panel.polygons(std::move(rings), kBuildingFill, 1.0, Stroke{kBuildingEdge, 0.8}, "buildings");
  } else if (world.bundle) {
    draw_roofs(panel, world.bundle->mesh);
  }
}

Panel& world_map_panel(Figure& fig, const planning::ScenarioWorld& world) {
  Panel& p = map_panel(fig, ground_range(world));
  draw_buildings(p, world);
  return p;
}

}  // namespace helio::app::plot
