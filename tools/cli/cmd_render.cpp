// airtree render: a quick look at a mesh without a 3D viewer. Orthographic views (anterior,
// left lateral, superior) with a z-buffer and headlight Lambert shading, written as one PNG.
// The mesh coordinates are taken as they are (world LPS mm from `reconstruct`, or ijk).
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "airtree/io/atomic_file.h"
#include "airtree/io/mesh_io.h"
#include "airtree/tree.h"
#include "cli.h"

namespace airtree::cli {
namespace {

struct Image {
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;
  void init(int width, int height) {
    w = width;
    h = height;
    rgb.assign(size_t(w) * size_t(h) * 3, 255);
  }
};

void put_u32(std::string* s, uint32_t v) {
  for (int i = 3; i >= 0; --i) s->push_back(char((v >> (8 * i)) & 0xff));
}

void put_chunk(std::string* out, const char* type, const std::string& data) {
  put_u32(out, uint32_t(data.size()));
  std::string body = std::string(type, 4) + data;
  out->append(body);
  put_u32(out, uint32_t(crc32(0, reinterpret_cast<const Bytef*>(body.data()), uInt(body.size()))));
}

Status write_png(const std::string& path, const Image& im) {
  std::string raw;
  raw.reserve(size_t(im.h) * (size_t(im.w) * 3 + 1));
  for (int y = 0; y < im.h; ++y) {
    raw.push_back(0);  // filter: none
    raw.append(reinterpret_cast<const char*>(&im.rgb[size_t(y) * size_t(im.w) * 3]),
               size_t(im.w) * 3);
  }
  uLongf zlen = compressBound(uLong(raw.size()));
  std::string z(zlen, '\0');
  if (compress2(reinterpret_cast<Bytef*>(&z[0]), &zlen, reinterpret_cast<const Bytef*>(raw.data()),
                uLong(raw.size()), 6) != Z_OK)
    return Status::Error(StatusCode::kInternal, path + ": png: deflate failed");
  z.resize(zlen);
  std::string png("\x89PNG\r\n\x1a\n", 8), ihdr;
  put_u32(&ihdr, uint32_t(im.w));
  put_u32(&ihdr, uint32_t(im.h));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB
  put_chunk(&png, "IHDR", ihdr);
  put_chunk(&png, "IDAT", z);
  put_chunk(&png, "IEND", "");
  return io::write_file_atomic(path, "png", png.data(), png.size());
}

// One view: screen x = dot(p, ax), screen y (up) = dot(p, ay), depth = dot(p, az) (smaller = nearer).
void render_view(const TriMesh& m, const double ax[3], const double ay[3], const double az[3],
                 const double lo[2], double scale, int x0, int size, bool faded, Image* im) {
  std::vector<float> zbuf(size_t(size) * size_t(size), std::numeric_limits<float>::infinity());
  const size_t nt = m.triangle_count();
  for (size_t t = 0; t < nt; ++t) {
    double sx[3], sy[3], sz[3], p[3][3];
    for (int c = 0; c < 3; ++c) {
      const float* v = &m.vertices[3 * size_t(m.triangles[3 * t + c])];
      for (int d = 0; d < 3; ++d) p[c][d] = v[d];
      sx[c] = ((p[c][0] * ax[0] + p[c][1] * ax[1] + p[c][2] * ax[2]) - lo[0]) * scale;
      sy[c] = size - 1 - ((p[c][0] * ay[0] + p[c][1] * ay[1] + p[c][2] * ay[2]) - lo[1]) * scale;
      sz[c] = p[c][0] * az[0] + p[c][1] * az[1] + p[c][2] * az[2];
    }
    double e1[3], e2[3], n[3];
    for (int d = 0; d < 3; ++d) e1[d] = p[1][d] - p[0][d], e2[d] = p[2][d] - p[0][d];
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    const double nl = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (nl <= 0) continue;
    const double facing = -(n[0] * az[0] + n[1] * az[1] + n[2] * az[2]) / nl;  // >0: towards viewer
    const double shade = 0.25 + 0.75 * std::fabs(facing);
    const bool front = facing >= 0;
    const int minx = std::max(0, int(std::floor(std::min({sx[0], sx[1], sx[2]}))));
    const int maxx = std::min(size - 1, int(std::ceil(std::max({sx[0], sx[1], sx[2]}))));
    const int miny = std::max(0, int(std::floor(std::min({sy[0], sy[1], sy[2]}))));
    const int maxy = std::min(size - 1, int(std::ceil(std::max({sy[0], sy[1], sy[2]}))));
    const double area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
    if (std::fabs(area) < 1e-12) continue;
    for (int y = miny; y <= maxy; ++y)
      for (int x = minx; x <= maxx; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        const double w0 = ((sx[1] - px) * (sy[2] - py) - (sx[2] - px) * (sy[1] - py)) / area;
        const double w1 = ((sx[2] - px) * (sy[0] - py) - (sx[0] - px) * (sy[2] - py)) / area;
        const double w2 = 1 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const float z = float(w0 * sz[0] + w1 * sz[1] + w2 * sz[2]);
        float& zb = zbuf[size_t(y) * size_t(size) + size_t(x)];
        if (z >= zb) continue;
        zb = z;
        // Outside faces warm, inside (back) faces blue: a wrongly oriented mesh shows at once.
        const double r = front ? 235 : 90, g = front ? 170 : 120, b = front ? 140 : 220;
        uint8_t* px8 = &im->rgb[(size_t(y) * size_t(im->w) + size_t(x0 + x)) * 3];
        // Under centrelines the mesh is washed out towards white so that the lines read through it.
        const double f = faded ? 0.35 : 1.0;
        px8[0] = uint8_t(255 - f * (255 - r * shade)),
        px8[1] = uint8_t(255 - f * (255 - g * shade)),
        px8[2] = uint8_t(255 - f * (255 - b * shade));
      }
  }
}

// Colour of a generation (0 = trachea): a fixed qualitative palette, cycling after 10.
void generation_colour(int g, uint8_t rgb[3]) {
  static const uint8_t kPalette[10][3] = {
      {0, 0, 0},     {200, 0, 0},   {0, 110, 220}, {0, 160, 0},  {150, 0, 190},
      {230, 120, 0}, {0, 170, 170}, {200, 0, 120}, {120, 90, 0}, {90, 90, 90}};
  const uint8_t* c = kPalette[g % 10];
  rgb[0] = c[0], rgb[1] = c[1], rgb[2] = c[2];
}

// Centrelines drawn over the (faded) mesh, far segments first, 2 px wide, coloured by generation,
// with a dot at every branch point.
void draw_tree(const AirwayTree& tree, const double ax[3], const double ay[3], const double az[3],
               const double lo[2], double scale, int x0, int size, Image* im) {
  struct Seg {
    double depth, x0, y0, x1, y1;
    int gen;
  };
  std::vector<Seg> segs;
  auto sx = [&](const std::array<double, 3>& p) {
    return (p[0] * ax[0] + p[1] * ax[1] + p[2] * ax[2] - lo[0]) * scale;
  };
  auto sy = [&](const std::array<double, 3>& p) {
    return size - 1 - (p[0] * ay[0] + p[1] * ay[1] + p[2] * ay[2] - lo[1]) * scale;
  };
  auto sz = [&](const std::array<double, 3>& p) {
    return p[0] * az[0] + p[1] * az[1] + p[2] * az[2];
  };
  for (const TreeBranch& b : tree.branches)
    for (size_t i = 1; i < b.points_mm.size(); ++i)
      segs.push_back({0.5 * (sz(b.points_mm[i - 1]) + sz(b.points_mm[i])), sx(b.points_mm[i - 1]),
                      sy(b.points_mm[i - 1]), sx(b.points_mm[i]), sy(b.points_mm[i]),
                      b.generation});
  std::sort(segs.begin(), segs.end(), [](const Seg& a, const Seg& b) { return a.depth > b.depth; });
  auto dot = [&](double x, double y, int r, const uint8_t c[3]) {
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const int px = int(std::lround(x)) + dx, py = int(std::lround(y)) + dy;
        if (dx * dx + dy * dy > r * r + r || px < 0 || py < 0 || px >= size || py >= size) continue;
        uint8_t* p = &im->rgb[(size_t(py) * size_t(im->w) + size_t(x0 + px)) * 3];
        p[0] = c[0], p[1] = c[1], p[2] = c[2];
      }
  };
  for (const Seg& s : segs) {
    uint8_t c[3];
    generation_colour(s.gen, c);
    const double len = std::hypot(s.x1 - s.x0, s.y1 - s.y0);
    const int steps = std::max(1, int(std::ceil(len * 2)));
    for (int k = 0; k <= steps; ++k) {
      const double t = double(k) / steps;
      dot(s.x0 + t * (s.x1 - s.x0), s.y0 + t * (s.y1 - s.y0), 1, c);
    }
  }
  const uint8_t black[3] = {0, 0, 0};
  for (const TreeBranch& b : tree.branches)
    if (!b.children.empty()) dot(sx(b.points_mm.back()), sy(b.points_mm.back()), 3, black);
}

}  // namespace

int cmd_render(Args& a) {
  std::string out, v;
  if (!a.take("-o", &out)) return usage_error("render needs -o OUT.png");
  int64_t size = 600;
  if (a.take("--size", &v) && !parse_int(v, 64, 4096, &size))
    return usage_error("invalid --size '" + v + "'");
  const bool with_tree = a.flag("--tree");
  std::vector<std::string> pos;
  std::string err;
  if (!a.positionals(&pos, &err)) return usage_error(err);
  if (pos.size() != 1) return usage_error("render takes exactly one MESH");
  if (std::string why = output_collision({{"input", pos[0]}}, {{"-o", out}}); !why.empty())
    return usage_error(why);
  TriMesh m;
  const std::string& in = pos[0];
  Status s = read_any_mesh(in, &m);  // by extension, PLY otherwise (cmd_analyze.cpp)
  if (!s.ok()) return fail(s);
  if (m.triangle_count() == 0)
    return fail(Status::Error(StatusCode::kInvalidInput, in + ": mesh has no triangles"));
  AirwayTree tree;
  if (with_tree && !(s = tree_of_mesh_file(in, 0, TreeParams{}, &tree)).ok()) return fail(s);
  // LPS: anterior view looks along +y (patient's right on the image's left), up = +z (superior).
  const double X[3] = {1, 0, 0}, Y[3] = {0, 1, 0}, Z[3] = {0, 0, 1}, mX[3] = {-1, 0, 0},
               mY[3] = {0, -1, 0};
  const double* views[3][3] = {
      {X, Z, Y}, {mY, Z, mX}, {X, mY, Z}};  // anterior, left lateral, superior
  double lo[3], hi[3];
  for (int d = 0; d < 3; ++d) lo[d] = std::numeric_limits<double>::infinity(), hi[d] = -lo[d];
  for (size_t i = 0; i < m.vertex_count(); ++i)
    for (int d = 0; d < 3; ++d)
      lo[d] = std::min(lo[d], double(m.vertices[3 * i + d])),
      hi[d] = std::max(hi[d], double(m.vertices[3 * i + d]));
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-9});
  const int sz = int(size);
  const double scale = (sz - 20) / extent;
  Image im;
  im.init(sz * 3, sz);
  for (int vi = 0; vi < 3; ++vi) {
    const double* ax = views[vi][0];
    const double* ay = views[vi][1];
    const double* az = views[vi][2];
    auto proj_lo = [&](const double* axis) {  // lowest projection of the bounding box, minus margin
      double m0 = 0;
      for (int d = 0; d < 3; ++d) m0 += axis[d] * (axis[d] >= 0 ? lo[d] : hi[d]);
      return m0;
    };
    auto proj_len = [&](const double* axis) {
      double l = 0;
      for (int d = 0; d < 3; ++d) l += std::fabs(axis[d]) * (hi[d] - lo[d]);
      return l;
    };
    const double l2[2] = {proj_lo(ax) - ((sz / scale) - proj_len(ax)) / 2,
                          proj_lo(ay) - ((sz / scale) - proj_len(ay)) / 2};
    render_view(m, ax, ay, az, l2, scale, vi * sz, sz, with_tree, &im);
    if (with_tree) draw_tree(tree, ax, ay, az, l2, scale, vi * sz, sz, &im);
  }
  if (!(s = write_png(out, im)).ok()) return fail_output(s);
  return kExitOk;
}

}  // namespace airtree::cli
