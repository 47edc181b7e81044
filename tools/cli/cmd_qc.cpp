// airtree qc: one PNG a reviewer scrolls through for a cohort. Top row: axial, coronal and
// sagittal slices of the CT in lung window (W 1500, L -600) through the airway, the airway's
// outline drawn over them; bottom row: the 3D views of `airtree render` (a mask file: its voxels
// projected, depth-shaded). Radiological convention: the patient's right on the image's left in
// axial and coronal, anterior up in axial, anterior on the left in sagittal, superior up in
// coronal and sagittal; pixels are square in mm (aspect from the spacing).
#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "airtree/io/volume_file.h"
#include "airtree/mesh_stats.h"
#include "airtree/rasterize.h"
#include "cli.h"
#include "picture.h"

namespace airtree::cli {

// The scan's name (also for batch): the file name without its volume extension; for a folder
// (a DICOM series) its parent's name too, "PATIENT/SERIES", since series folders are often
// named alike.
std::string scan_name(std::string p) {
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const size_t slash = p.find_last_of('/');
  std::string name = slash == std::string::npos ? p : p.substr(slash + 1);
  for (const char* ext :
       {".nii.gz", ".seg.nrrd", ".nii", ".hdr", ".img", ".mhd", ".mha", ".nrrd", ".nhdr", ".dcm"}) {
    const std::string e = ext;
    if (name.size() > e.size()) {
      std::string tail = name.substr(name.size() - e.size());
      for (char& c : tail) c = char(std::tolower(static_cast<unsigned char>(c)));
      if (tail == e) return name.substr(0, name.size() - e.size());
    }
  }
  return name;
}

std::string folder_scan_name(const std::string& p) {
  std::string q = p;
  while (q.size() > 1 && q.back() == '/') q.pop_back();
  const size_t slash = q.find_last_of('/');
  if (slash == std::string::npos || slash == 0) return scan_name(q);
  return scan_name(q.substr(0, slash)) + "/" + scan_name(q);
}

// From cmd_analyze.cpp: a mesh file by its extension, and its reader.
bool is_mesh_path(const std::string& p);
Status read_any_mesh(const std::string& in, TriMesh* m);

namespace {

constexpr double kWindowLevel = -600, kWindowWidth = 1500;
const uint8_t kOutline[3] = {40, 255, 40};  // never a grey: the CT is drawn in greys only
const uint8_t kWhite[3] = {255, 255, 255}, kBlack[3] = {0, 0, 0}, kDark[3] = {40, 40, 40};
const uint8_t kTick[3] = {0, 200, 255};  // the other panels' slice positions
constexpr int kHeader = 28;              // pixels of the title bar

// Text on a dark box, readable over any part of a slice.
void label(Image* im, int x, int y, const std::string& text) {
  im->fill_rect(x - 2, y - 2, text_width(text, 2) + 2, 18, kDark);
  draw_text(im, x, y, text, 2, kWhite);
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// Index axis that runs closest to each world (LPS) axis, and its sign along that axis: a
// permutation, chosen greedily by the largest direction cosines.
void world_axes(const VolumeGeometry& g, int axis[3], int sign[3]) {
  bool used_w[3] = {false, false, false}, used_c[3] = {false, false, false};
  for (int n = 0; n < 3; ++n) {
    int bw = 0, bc = 0;
    double best = -1;
    for (int w = 0; w < 3; ++w)
      for (int c = 0; c < 3; ++c)
        if (!used_w[w] && !used_c[c] && std::fabs(g.direction[3 * w + c]) > best)
          best = std::fabs(g.direction[3 * w + c]), bw = w, bc = c;
    used_w[bw] = used_c[bc] = true;
    axis[bw] = bc;
    sign[bw] = g.direction[3 * bw + bc] >= 0 ? 1 : -1;
  }
}

// A slice view: the world axis it cuts (0 x, 1 y, 2 z), the world axis and sense of screen-right
// and of screen-down, and the patient directions at its left, right, top and bottom edges.
struct SliceSpec {
  const char* name;
  int normal, right, right_sense, down, down_sense;
  const char* edges[4];
};
const SliceSpec kSlices[3] = {
    {"AXIAL", 2, 0, +1, 1, +1, {"R", "L", "A", "P"}},
    {"CORONAL", 1, 0, +1, 2, -1, {"R", "L", "S", "I"}},
    {"SAGITTAL", 0, 1, +1, 2, -1, {"A", "P", "S", "I"}},
};

struct Overlay {
  std::vector<uint8_t> mask;  // on the CT grid
  double volume_ml = 0;
  uint64_t voxels = 0;
};

// One slice panel (size x size) of the CT with the mask's outline; returns the slice's label.
// slices[a]: the index of the slice shown across index axis a (the other panels' positions are
// marked by ticks at the edges).
std::string draw_slice(const VolumeView& v, const Overlay& ov, const SliceSpec& sp,
                       const int axis[3], const int sign[3], const int64_t slices[3], int size,
                       Image* im) {
  const VolumeGeometry& g = v.geometry;
  const int n = axis[sp.normal], r = axis[sp.right], d = axis[sp.down];
  const int64_t slice = slices[n];
  const bool flip_r = sign[sp.right] != sp.right_sense, flip_d = sign[sp.down] != sp.down_sense;
  const double wmm = double(g.dims[r]) * g.spacing[r], hmm = double(g.dims[d]) * g.spacing[d];
  const double scale = std::min((size - 4) / wmm, (size - 4) / hmm);  // pixels per mm
  const int w = std::max(1, int(std::lround(wmm * scale))),
            h = std::max(1, int(std::lround(hmm * scale)));
  const int x0 = (size - w) / 2, y0 = (size - h) / 2;
  im->init(size, size, 0);
  std::vector<uint8_t> inside(size_t(w) * size_t(h), 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double u = (x + 0.5) / w * double(g.dims[r]) - 0.5;
      double t = (y + 0.5) / h * double(g.dims[d]) - 0.5;
      if (flip_r) u = double(g.dims[r] - 1) - u;
      if (flip_d) t = double(g.dims[d] - 1) - t;
      double p[3];
      p[n] = double(slice), p[r] = u, p[d] = t;
      const double hu = v.sample(p[0], p[1], p[2]);
      const double grey =
          std::clamp((hu - (kWindowLevel - kWindowWidth / 2)) / kWindowWidth, 0.0, 1.0);
      const uint8_t c = uint8_t(std::lround(255 * grey));
      const uint8_t rgb[3] = {c, c, c};
      im->set(x0 + x, y0 + y, rgb);
      int64_t q[3];
      for (int a = 0; a < 3; ++a)
        q[a] = std::clamp<int64_t>(int64_t(std::lround(p[a])), 0, g.dims[a] - 1);
      inside[size_t(y) * size_t(w) + size_t(x)] =
          ov.mask[size_t(q[0] + g.dims[0] * (q[1] + g.dims[1] * q[2]))];
    }
  // The outline: both pixels of every 4-neighbour pair that differ (2 pixels wide).
  auto in = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && inside[size_t(y) * size_t(w) + size_t(x)];
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool c = in(x, y);
      if (c != in(x - 1, y) || c != in(x + 1, y) || c != in(x, y - 1) || c != in(x, y + 1))
        if (c || (x > 0 && x < w - 1 && y > 0 && y < h - 1)) im->set(x0 + x, y0 + y, kOutline);
    }
  // Where the other two panels cut this one: ticks at the image's edges.
  auto tick_x = [&](int64_t idx) {
    const double u = flip_r ? double(g.dims[r] - 1 - idx) : double(idx);
    return x0 + int((u + 0.5) / double(g.dims[r]) * w);
  };
  auto tick_y = [&](int64_t idx) {
    const double t = flip_d ? double(g.dims[d] - 1 - idx) : double(idx);
    return y0 + int((t + 0.5) / double(g.dims[d]) * h);
  };
  const int tx = tick_x(slices[r]), ty = tick_y(slices[d]);
  im->fill_rect(tx - 1, y0, 2, 12, kTick);
  im->fill_rect(tx - 1, y0 + h - 12, 2, 12, kTick);
  im->fill_rect(x0, ty - 1, 12, 2, kTick);
  im->fill_rect(x0 + w - 12, ty - 1, 12, 2, kTick);
  // Patient directions at the edges.
  label(im, 4, size / 2 - 7, sp.edges[0]);
  label(im, size - 4 - text_width(sp.edges[1], 2), size / 2 - 7, sp.edges[1]);
  label(im, size / 2 - 5, 26, sp.edges[2]);
  label(im, size / 2 - 5, size - 18, sp.edges[3]);
  double c[3] = {0, 0, 0}, world[3];
  c[n] = double(slice);
  g.index_to_world(c, world);
  const char* wn[3] = {"X", "Y", "Z"};
  return std::string(sp.name) + " " + "IJK"[n] + "=" + std::to_string(slice) + " " + wn[sp.normal] +
         fmt("=%.1f MM", world[sp.normal]);
}

// The 3D views of a mask file: every mask voxel projected into the views of `render` (anterior,
// left lateral, inferior), nearest voxel kept, shaded by its depth.
void project_mask(const VolumeGeometry& g, const std::vector<uint8_t>& mask, int size, Image* im) {
  const double views[3][3][3] = {{{1, 0, 0}, {0, 0, 1}, {0, 1, 0}},
                                 {{0, 1, 0}, {0, 0, 1}, {-1, 0, 0}},
                                 {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}}};
  std::vector<double> pts;
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = std::numeric_limits<double>::infinity(), hi[a] = -lo[a];
  for (int64_t k = 0; k < g.dims[2]; ++k)
    for (int64_t j = 0; j < g.dims[1]; ++j)
      for (int64_t i = 0; i < g.dims[0]; ++i)
        if (mask[size_t(i + g.dims[0] * (j + g.dims[1] * k))]) {
          const double ijk[3] = {double(i), double(j), double(k)};
          double w[3];
          g.index_to_world(ijk, w);
          for (int a = 0; a < 3; ++a) {
            pts.push_back(w[a]);
            lo[a] = std::min(lo[a], w[a]), hi[a] = std::max(hi[a], w[a]);
          }
        }
  im->init(3 * size, size);
  if (pts.empty()) return;
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-9});
  const double scale = (size - 20) / extent;
  const double vox = std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  const int splat = std::max(1, int(std::ceil(vox * scale)));
  for (int vi = 0; vi < 3; ++vi) {
    const double* ax = views[vi][0];
    const double* ay = views[vi][1];
    const double* az = views[vi][2];
    auto dot = [&](const double* p, const double* e) {
      return p[0] * e[0] + p[1] * e[1] + p[2] * e[2];
    };
    double c[3], zlo = std::numeric_limits<double>::infinity(), zhi = -zlo;
    for (int a = 0; a < 3; ++a) c[a] = 0.5 * (lo[a] + hi[a]);
    for (size_t p = 0; p < pts.size(); p += 3)
      zlo = std::min(zlo, dot(&pts[p], az)), zhi = std::max(zhi, dot(&pts[p], az));
    std::vector<double> zbuf(size_t(size) * size_t(size), std::numeric_limits<double>::infinity());
    for (size_t p = 0; p < pts.size(); p += 3) {
      const double sx = size / 2.0 + (dot(&pts[p], ax) - dot(c, ax)) * scale;
      const double sy = size / 2.0 - (dot(&pts[p], ay) - dot(c, ay)) * scale;
      const double z = dot(&pts[p], az);
      const double shade = 1.0 - 0.7 * (z - zlo) / std::max(zhi - zlo, 1e-9);
      const uint8_t rgb[3] = {uint8_t(235 * shade), uint8_t(170 * shade), uint8_t(140 * shade)};
      for (int dy = 0; dy < splat; ++dy)
        for (int dx = 0; dx < splat; ++dx) {
          const int x = int(sx) - splat / 2 + dx, y = int(sy) - splat / 2 + dy;
          if (x < 0 || y < 0 || x >= size || y >= size) continue;
          double& zb = zbuf[size_t(y) * size_t(size) + size_t(x)];
          if (z >= zb) continue;
          zb = z;
          im->set(vi * size + x, y, rgb);
        }
    }
  }
}

}  // namespace

int cmd_qc(Args& a) {
  std::string out, v, name, series;
  if (!a.take("-o", &out)) return usage_error("qc needs -o QC.png");
  int64_t size = 400;
  if (a.take("--size", &v) && !parse_int(v, 128, 2048, &size))
    return usage_error("invalid --size '" + v + "' (128 to 2048)");
  a.take("--name", &name);
  a.take("--series", &series);
  int64_t label_value = -1;  // a mask: voxels > 0.5, or exactly this label
  if (a.take("--label", &v) && !parse_int(v, 0, 65535, &label_value))
    return usage_error("invalid --label '" + v + "' (0 to 65535)");
  InputOptions in;
  std::string err;
  if (!parse_input_options(a, &in, &err)) return usage_error(err);
  std::vector<std::string> pos;
  if (!a.positionals(&pos, &err)) return usage_error(err);
  if (label_value >= 0 && pos.size() == 2 && is_mesh_path(pos[1]))
    return usage_error("--label is for a mask file, not a mesh");
  if (pos.size() != 2) return usage_error("qc takes an INPUT and a MESH or MASK");
  if (out.size() < 4 || out.compare(out.size() - 4, 4, ".png") != 0)
    return usage_error("qc writes a .png, not '" + out + "'");
  if (std::string why =
          output_collision({{"INPUT", pos[0]}, {"MESH_OR_MASK", pos[1]}}, {{"-o", out}});
      !why.empty())
    return usage_error(why);
  if (name.empty()) {
    struct stat st;
    name = ::stat(pos[0].c_str(), &st) == 0 && S_ISDIR(st.st_mode) ? folder_scan_name(pos[0])
                                                                   : scan_name(pos[0]);
  }

  io::ReadOptions ro;
  ro.dicom_series = series;
  ro.allow_external_data = in.allow_external_data;
  if (in.memory_limit_bytes != 0) ro.max_inflated_bytes = in.memory_limit_bytes;
  io::VolumeFile ct;
  Status s = io::open_volume(pos[0], ro, &ct);
  if (!s.ok()) return fail(s);
  const VolumeView& view = ct.view();
  const VolumeGeometry& g = view.geometry;
  const size_t nvox = size_t(g.voxel_count());

  // The airway on the CT grid: a mesh (world LPS mm) scan-converted, or a mask file resampled
  // (nearest voxel, through world coordinates, so any mask grid overlaying the scan works).
  Overlay ov;
  TriMesh world;
  const bool is_mesh = is_mesh_path(pos[1]);
  if (is_mesh) {
    if (!(s = read_any_mesh(pos[1], &world)).ok()) return fail(s);
    if (world.triangle_count() == 0)
      return fail(Status::Error(StatusCode::kInvalidInput, pos[1] + ": mesh has no triangles"));
    TriMesh ijk = world;
    for (size_t i = 0; i < ijk.vertex_count(); ++i) {
      const double w[3] = {world.vertices[3 * i], world.vertices[3 * i + 1],
                           world.vertices[3 * i + 2]};
      double q[3];
      if (!g.world_to_index(w, q))
        return fail(Status::Error(StatusCode::kInvalidInput, pos[0] + ": singular direction"));
      for (int d = 0; d < 3; ++d) ijk.vertices[3 * i + d] = float(q[d]);
    }
    if (!(s = rasterize_mesh(ijk, g, &ov.mask)).ok()) return fail(s);
    ov.volume_ml = mesh_stats(world, VolumeGeometry{}).volume_ml;
  } else {
    io::ReadOptions mo;
    mo.allow_external_data = in.allow_external_data;
    io::VolumeFile mf;
    if (!(s = io::open_volume(pos[1], mo, &mf)).ok()) return fail(s);
    const VolumeView& m = mf.view();
    const VolumeGeometry& mg = m.geometry;
    auto in_mask = [&](float x) {
      return label_value < 0 ? x > 0.5f : std::fabs(x - float(label_value)) < 0.25f;
    };
    uint64_t count = 0;
    for (int64_t k = 0; k < mg.dims[2]; ++k)
      for (int64_t j = 0; j < mg.dims[1]; ++j)
        for (int64_t i = 0; i < mg.dims[0]; ++i) count += in_mask(m.hu(i, j, k));
    ov.volume_ml = double(count) * mg.spacing[0] * mg.spacing[1] * mg.spacing[2] / 1000.0;
    ov.mask.assign(nvox, 0);
    for (int64_t k = 0; k < g.dims[2]; ++k)
      for (int64_t j = 0; j < g.dims[1]; ++j)
        for (int64_t i = 0; i < g.dims[0]; ++i) {
          const double ijk[3] = {double(i), double(j), double(k)};
          double w[3], q[3];
          g.index_to_world(ijk, w);
          if (!mg.world_to_index(w, q))
            return fail(Status::Error(StatusCode::kInvalidInput, pos[1] + ": singular direction"));
          int64_t qi[3];
          bool ok = true;
          for (int d = 0; d < 3; ++d) {
            qi[d] = int64_t(std::floor(q[d] + 0.5));
            ok = ok && qi[d] >= 0 && qi[d] < mg.dims[d];
          }
          if (ok && in_mask(m.hu(qi[0], qi[1], qi[2])))
            ov.mask[size_t(i + g.dims[0] * (j + g.dims[1] * k))] = 1;
        }
  }
  std::vector<uint64_t> per_index[3];
  for (int d = 0; d < 3; ++d) per_index[d].assign(size_t(g.dims[d]), 0);
  for (int64_t k = 0; k < g.dims[2]; ++k)
    for (int64_t j = 0; j < g.dims[1]; ++j)
      for (int64_t i = 0; i < g.dims[0]; ++i)
        if (ov.mask[size_t(i + g.dims[0] * (j + g.dims[1] * k))])
          ++per_index[0][size_t(i)], ++per_index[1][size_t(j)], ++per_index[2][size_t(k)],
              ++ov.voxels;
  if (ov.voxels == 0)
    return fail(Status::Error(StatusCode::kInvalidInput,
                              pos[1] + ": does not overlap " + pos[0] +
                                  (is_mesh ? " (qc reads a mesh in world LPS mm, not --space ijk)"
                                           : " (an empty mask, or another scan's)")));

  // Each slice through the airway where it is widest: the index along the cut axis holding the
  // most airway voxels (axial: the main bronchi near the carina; coronal: the trachea and the
  // main bronchi; sagittal: the trachea or a main bronchus).
  int axis[3], sign[3];
  world_axes(g, axis, sign);
  const int P = int(size);
  Image page;
  page.init(3 * P, kHeader + 2 * P, 255);
  page.fill_rect(0, 0, 3 * P, kHeader, kDark);
  char dims[160];
  std::snprintf(dims, sizeof dims, "%lldX%lldX%lld, %.2fX%.2fX%.2f MM", (long long)g.dims[0],
                (long long)g.dims[1], (long long)g.dims[2], g.spacing[0], g.spacing[1],
                g.spacing[2]);
  draw_text(&page, 8, 7, name + "   AIRWAY " + fmt("%.1f ML", ov.volume_ml) + "   " + dims, 2,
            kWhite);
  int64_t slices[3];
  for (int a = 0; a < 3; ++a)
    slices[a] =
        int64_t(std::max_element(per_index[a].begin(), per_index[a].end()) - per_index[a].begin());
  for (int vi = 0; vi < 3; ++vi) {
    Image panel;
    const std::string text = draw_slice(view, ov, kSlices[vi], axis, sign, slices, P, &panel);
    label(&panel, 4, 4, text);
    page.blit(panel, vi * P, kHeader);
  }
  Image views;
  if (is_mesh)
    render_mesh_views(world, P, nullptr, &views);
  else
    project_mask(g, ov.mask, P, &views);
  const char* vnames[3] = {"3D ANTERIOR", "3D LEFT", "3D INFERIOR"};
  const char* vedges[3][2] = {{"R", "L"}, {"A", "P"}, {"R", "L"}};
  for (int vi = 0; vi < 3; ++vi) {
    draw_text(&views, vi * P + 4, 4, vnames[vi], 2, kBlack);
    draw_text(&views, vi * P + 4, P / 2 - 7, vedges[vi][0], 2, kBlack);
    draw_text(&views, vi * P + P - 4 - text_width(vedges[vi][1], 2), P / 2 - 7, vedges[vi][1], 2,
              kBlack);
  }
  page.blit(views, 0, kHeader + P);
  for (int x = 0; x < 3 * P; ++x) page.set(x, kHeader + P, kDark);  // row separator
  for (int vi = 1; vi < 3; ++vi)
    for (int y = kHeader; y < kHeader + 2 * P; ++y) page.set(vi * P, y, kDark);
  if (!(s = write_png(out, page)).ok()) return fail_output(s);
  return kExitOk;
}

}  // namespace airtree::cli
