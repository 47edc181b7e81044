// Pictures for the CLI (`render`, `qc`): an RGB image, its PNG writer, the mesh views of
// `airtree render` and a 5x7 bitmap font for labels.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "airtree/mesh.h"
#include "airtree/status.h"
#include "airtree/tree.h"

namespace airtree::cli {

struct Image {
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;  // row-major, top row first, 3 bytes per pixel
  void init(int width, int height, uint8_t grey = 255) {
    w = width;
    h = height;
    rgb.assign(size_t(w) * size_t(h) * 3, grey);
  }
  uint8_t* at(int x, int y) { return &rgb[(size_t(y) * size_t(w) + size_t(x)) * 3]; }
  void set(int x, int y, const uint8_t c[3]) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    uint8_t* p = at(x, y);
    p[0] = c[0], p[1] = c[1], p[2] = c[2];
  }
  // Copies src with its top-left corner at (x0, y0), clipped to this image.
  void blit(const Image& src, int x0, int y0);
  void fill_rect(int x0, int y0, int width, int height, const uint8_t c[3]);
};

// 8-bit RGB PNG (zlib deflate, filter none), written atomically.
Status write_png(const std::string& path, const Image& im);

// The three orthographic views of `airtree render` (anterior, left lateral, superior; mesh
// coordinates as they are, LPS mm for world meshes) side by side: *im becomes 3*size x size.
// tree: centrelines drawn over the faded mesh, or null.
void render_mesh_views(const TriMesh& mesh, int size, const AirwayTree* tree, Image* im);

// Text in a 5x7 bitmap font (upper case, digits, " .,:;=+-_/()%#<>[]'*"; lower case is drawn
// as upper case, anything else as a box), each font pixel a scale x scale block, a 1-pixel
// font gap between characters; (x, y) is the top-left corner. Returns the width drawn.
int draw_text(Image* im, int x, int y, const std::string& text, int scale, const uint8_t c[3]);
inline int text_width(const std::string& text, int scale) { return int(text.size()) * 6 * scale; }

}  // namespace airtree::cli
