#include "engine/model/export.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"

namespace fl::model {

namespace fs = std::filesystem;

namespace {

cv::Point3d yUp(const cv::Point3d& p) { return {p.x, p.z, -p.y}; }

std::string pngBytes(const cv::Mat& image, const std::string& where) {
  std::vector<unsigned char> buf;
  if (!cv::imencode(".png", image, buf)) throw Error(where, "PNG encoding failed");
  return std::string(buf.begin(), buf.end());
}

std::string materialName(const BuildingModel& m, int group) {
  if (group == m.roofGroup()) return "roof";
  if (group == m.floorGroup()) return "floor";
  auto it = m.textures.find(group);
  return it != m.textures.end() ? it->second.name : "wall";
}

std::string num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << (std::abs(v) < 1e-12 ? 0.0 : v);
  return s.str();
}

}  // namespace

ExportResult writeObj(const BuildingModel& m, const fs::path& out) {
  const fs::path dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
  const std::string stem = out.stem().string();
  std::error_code ec;
  fs::create_directories(dir, ec);
  ExportResult result;
  result.files.push_back(fs::absolute(out));
  result.files.push_back(fs::absolute(dir / (stem + ".mtl")));

  std::ostringstream mtl;
  mtl << "# facadelab building " << m.id << "\n";
  mtl << "newmtl wall\nKd " << kNeutralWall[0] << " " << kNeutralWall[1] << " " << kNeutralWall[2]
      << "\nKa 0 0 0\nKs 0 0 0\nd 1\nillum 1\n\n";
  mtl << "newmtl roof\nKd " << kRoof[0] << " " << kRoof[1] << " " << kRoof[2]
      << "\nKa 0 0 0\nKs 0 0 0\nd 1\nillum 1\n\n";
  mtl << "newmtl floor\nKd " << kRoof[0] << " " << kRoof[1] << " " << kRoof[2]
      << "\nKa 0 0 0\nKs 0 0 0\nd 1\nillum 1\n\n";
  for (const auto& [facade, tex] : m.textures) {
    const std::string file = stem + "_" + tex.name + ".png";
    atomicWriteFile(dir / file, pngBytes(tex.image, (dir / file).string()));
    result.files.push_back(fs::absolute(dir / file));
    mtl << "newmtl " << tex.name << "\nKd 1 1 1\nKa 0 0 0\nKs 0 0 0\nd 1\nillum 1\nmap_Kd "
        << file << "\n\n";
  }
  atomicWriteFile(dir / (stem + ".mtl"), mtl.str());

  std::ostringstream obj;
  obj << "# facadelab building " << m.id << ": " << m.facades.size() << " facades, height "
      << num(m.height) << " m\n# y-up metres; footprint origin (" << num(m.origin.x) << ", "
      << num(m.origin.y) << ") subtracted\n";
  obj << "mtllib " << stem << ".mtl\no building_" << (m.id.empty() ? "0" : m.id) << "\n";
  for (const auto& v : m.vertices) {
    const cv::Point3d p = yUp(v);
    obj << "v " << num(p.x) << " " << num(p.y) << " " << num(p.z) << "\n";
  }
  for (const auto& t : m.uvs) obj << "vt " << num(t.x) << " " << num(t.y) << "\n";
  // Normals: one per facade, then roof (up) and floor (down).
  for (const auto& f : m.facades) {
    const cv::Point3d n = yUp(f.normal);
    obj << "vn " << num(n.x) << " " << num(n.y) << " " << num(n.z) << "\n";
  }
  obj << "vn 0 1 0\nvn 0 -1 0\n";
  int current = -1;
  for (const auto& t : m.triangles) {
    if (t.group != current) {
      current = t.group;
      const std::string g = current == m.roofGroup()    ? std::string("roof")
                            : current == m.floorGroup() ? std::string("floor")
                                                        : "facade_" + std::to_string(current);
      obj << "g " << g << "\nusemtl " << materialName(m, current) << "\n";
    }
    const int vn = t.group + 1;  // facades 1..n, roof n+1, floor n+2
    obj << "f";
    for (int k = 0; k < 3; ++k)
      obj << " " << t.v[static_cast<std::size_t>(k)] + 1 << "/" << t.t[static_cast<std::size_t>(k)] + 1 << "/" << vn;
    obj << "\n";
  }
  atomicWriteFile(out, obj.str());
  return result;
}

ExportResult writeGlb(const BuildingModel& m, const fs::path& out) {
  using nlohmann::json;
  std::string bin;
  auto align4 = [&bin] { while (bin.size() % 4) bin.push_back('\0'); };
  json bufferViews = json::array(), accessors = json::array(), meshes_prims = json::array();
  json materials = json::array(), images = json::array(), textures = json::array();

  auto addView = [&](const void* data, std::size_t bytes, int target) {
    align4();
    json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
    if (target) v["target"] = target;
    bin.append(static_cast<const char*>(data), bytes);
    bufferViews.push_back(v);
    return static_cast<int>(bufferViews.size()) - 1;
  };

  // Materials: wall, roof, then one per texture.
  auto pbr = [](const double* rgb) {
    return json{{"baseColorFactor", {rgb[0], rgb[1], rgb[2], 1.0}},
                {"metallicFactor", 0.0}, {"roughnessFactor", 1.0}};
  };
  materials.push_back({{"name", "wall"}, {"pbrMetallicRoughness", pbr(kNeutralWall)}});
  materials.push_back({{"name", "roof"}, {"pbrMetallicRoughness", pbr(kRoof)}});
  std::map<int, int> materialOf;
  for (const auto& [facade, tex] : m.textures) {
    const std::string png = pngBytes(tex.image, out.string());
    const int view = addView(png.data(), png.size(), 0);
    images.push_back({{"bufferView", view}, {"mimeType", "image/png"}, {"name", tex.name}});
    textures.push_back({{"source", images.size() - 1}, {"sampler", 0}});
    materials.push_back({{"name", tex.name},
                         {"pbrMetallicRoughness",
                          {{"baseColorTexture", {{"index", textures.size() - 1}}},
                           {"metallicFactor", 0.0}, {"roughnessFactor", 1.0}}}});
    materialOf[facade] = static_cast<int>(materials.size()) - 1;
  }

  // One primitive per group, vertices unshared (glTF has one index per vertex).
  std::map<int, std::vector<const Triangle*>> groups;
  for (const auto& t : m.triangles) groups[t.group].push_back(&t);
  for (const auto& [group, tris] : groups) {
    std::vector<float> pos, nrm, uv;
    std::vector<std::uint32_t> idx;
    float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
    for (const Triangle* t : tris) {
      const cv::Point3d n = yUp(triangleNormal(m, *t));
      for (int k = 0; k < 3; ++k) {
        const cv::Point3d p = yUp(m.vertices[static_cast<std::size_t>(t->v[static_cast<std::size_t>(k)])]);
        const cv::Point2d q = m.uvs[static_cast<std::size_t>(t->t[static_cast<std::size_t>(k)])];
        const float pf[3] = {static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z)};
        for (int c = 0; c < 3; ++c) {
          pos.push_back(pf[c]);
          lo[c] = std::min(lo[c], pf[c]);
          hi[c] = std::max(hi[c], pf[c]);
        }
        nrm.insert(nrm.end(), {static_cast<float>(n.x), static_cast<float>(n.y), static_cast<float>(n.z)});
        uv.insert(uv.end(), {static_cast<float>(q.x), static_cast<float>(1.0 - q.y)});  // top-left origin
        idx.push_back(static_cast<std::uint32_t>(idx.size()));
      }
    }
    const std::size_t count = idx.size();
    auto accessor = [&](int view, int type, std::size_t cnt, const char* kind) {
      accessors.push_back({{"bufferView", view}, {"componentType", type}, {"count", cnt}, {"type", kind}});
      return static_cast<int>(accessors.size()) - 1;
    };
    const int aPos = accessor(addView(pos.data(), pos.size() * 4, 34962), 5126, count, "VEC3");
    accessors[static_cast<std::size_t>(aPos)]["min"] = {lo[0], lo[1], lo[2]};
    accessors[static_cast<std::size_t>(aPos)]["max"] = {hi[0], hi[1], hi[2]};
    const int aNrm = accessor(addView(nrm.data(), nrm.size() * 4, 34962), 5126, count, "VEC3");
    const int aUv = accessor(addView(uv.data(), uv.size() * 4, 34962), 5126, count, "VEC2");
    const int aIdx = accessor(addView(idx.data(), idx.size() * 4, 34963), 5125, count, "SCALAR");
    int material = group >= m.roofGroup() ? 1 : 0;
    if (auto it = materialOf.find(group); it != materialOf.end()) material = it->second;
    meshes_prims.push_back({{"attributes", {{"POSITION", aPos}, {"NORMAL", aNrm}, {"TEXCOORD_0", aUv}}},
                            {"indices", aIdx}, {"material", material}, {"mode", 4}});
  }
  align4();

  json gltf = {{"asset", {{"version", "2.0"}, {"generator", "facadelab"}}},
               {"scene", 0},
               {"scenes", {{{"nodes", {0}}}}},
               {"nodes", {{{"mesh", 0}, {"name", "building_" + m.id}}}},
               {"meshes", {{{"primitives", meshes_prims}, {"name", "building_" + m.id}}}},
               {"materials", materials},
               {"accessors", accessors},
               {"bufferViews", bufferViews},
               {"buffers", {{{"byteLength", bin.size()}}}}};
  if (!images.empty()) {
    gltf["images"] = images;
    gltf["textures"] = textures;
    gltf["samplers"] = {{{"magFilter", 9729}, {"minFilter", 9987}, {"wrapS", 33071}, {"wrapT", 33071}}};
  }
  std::string js = gltf.dump();
  while (js.size() % 4) js.push_back(' ');

  std::string file;
  auto u32 = [&file](std::uint32_t v) {
    char b[4];
    std::memcpy(b, &v, 4);  // glTF is little-endian, as is every platform we build on
    file.append(b, 4);
  };
  u32(0x46546C67u);  // "glTF"
  u32(2);
  u32(static_cast<std::uint32_t>(12 + 8 + js.size() + 8 + bin.size()));
  u32(static_cast<std::uint32_t>(js.size()));
  u32(0x4E4F534Au);  // "JSON"
  file += js;
  u32(static_cast<std::uint32_t>(bin.size()));
  u32(0x004E4942u);  // "BIN\0"
  file += bin;
  if (out.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(out.parent_path(), ec);
  }
  atomicWriteFile(out, file);
  return ExportResult{{fs::absolute(out)}};
}

ExportResult writeModel(const BuildingModel& model, const fs::path& out) {
  const std::string ext = out.extension().string();
  if (ext == ".obj") return writeObj(model, out);
  if (ext == ".glb") return writeGlb(model, out);
  throw InputError(out.string(), "model format is chosen by the extension: .obj or .glb");
}

BuildingModel buildingFromFootprints(const io::FeatureCollection& fc, const std::string& id,
                                     double height, const std::string& where) {
  std::string ids;
  for (std::size_t i = 0; i < fc.features.size(); ++i) {
    const auto& f = fc.features[i];
    if (f.polygons.empty()) continue;
    if (f.id == id) {
      const double h = std::isfinite(height) ? height : f.height();
      std::string context = where;
      context += ": building '";
      context += id;
      context += "'";
      BuildingModel m = extrudeFootprint(f.polygons.front(), h, context);
      m.id = id;
      return m;
    }
    if (ids.size() < 200) ids += (ids.empty() ? "" : ", ") + f.id;
  }
  throw InputError(where, "no building '" + id + "'; ids: " + (ids.empty() ? "(none)" : ids));
}

}  // namespace fl::model
