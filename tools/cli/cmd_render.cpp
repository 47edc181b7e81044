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

#include "airtree/io/mesh_io.h"
#include "airtree/io/atomic_file.h"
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
    raw.append(reinterpret_cast<const char*>(&im.rgb[size_t(y) * size_t(im.w) * 3]), size_t(im.w) * 3);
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
                 const double lo[2], double scale, int x0, int size, Image* im) {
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
        px8[0] = uint8_t(r * shade), px8[1] = uint8_t(g * shade), px8[2] = uint8_t(b * shade);
      }
  }
}

}  // namespace

int cmd_render(Args& a) {
  std::string out, v;
  if (!a.take("-o", &out)) return usage_error("render needs -o OUT.png");
  int64_t size = 600;
  if (a.take("--size", &v) && !parse_int(v, 64, 4096, &size)) return usage_error("invalid --size '" + v + "'");
  std::vector<std::string> pos;
  std::string err;
  if (!a.positionals(&pos, &err)) return usage_error(err);
  if (pos.size() != 1) return usage_error("render takes exactly one MESH");
  if (std::string why = output_collision({{"input", pos[0]}}, {{"-o", out}}); !why.empty()) return usage_error(why);
  TriMesh m;
  const std::string& in = pos[0];
  const std::string ext = in.size() >= 4 ? in.substr(in.size() - 4) : "";
  Status s = ext == ".stl" ? io::read_mesh_stl(in, &m) : ext == ".obj" ? io::read_mesh_obj(in, &m) : io::read_mesh_ply(in, &m);
  if (!s.ok()) return fail(s);
  if (m.triangle_count() == 0) return fail(Status::Error(StatusCode::kInvalidInput, in + ": mesh has no triangles"));
  // LPS: anterior view looks along +y (patient's right on the image's left), up = +z (superior).
  const double X[3] = {1, 0, 0}, Y[3] = {0, 1, 0}, Z[3] = {0, 0, 1}, mX[3] = {-1, 0, 0}, mY[3] = {0, -1, 0};
  const double* views[3][3] = {{X, Z, Y}, {mY, Z, mX}, {X, mY, Z}};  // anterior, left lateral, superior
  double lo[3], hi[3];
  for (int d = 0; d < 3; ++d) lo[d] = std::numeric_limits<double>::infinity(), hi[d] = -lo[d];
  for (size_t i = 0; i < m.vertex_count(); ++i)
    for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], double(m.vertices[3 * i + d])), hi[d] = std::max(hi[d], double(m.vertices[3 * i + d]));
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
    const double l2[2] = {proj_lo(ax) - ((sz / scale) - proj_len(ax)) / 2, proj_lo(ay) - ((sz / scale) - proj_len(ay)) / 2};
    render_view(m, ax, ay, az, l2, scale, vi * sz, sz, &im);
  }
  if (!(s = write_png(out, im)).ok()) return fail_output(s);
  return kExitOk;
}

}  // namespace airtree::cli
