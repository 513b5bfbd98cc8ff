#include "engine/io/project.h"

#include <fstream>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/io/json_depth.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace fl::io {

namespace {

fs::path projectDir(const fs::path& projectFile) {
  return fs::absolute(projectFile).lexically_normal().parent_path();
}

// Stored form of an in-memory path: relative to the project folder when both share a root
// (so a moved or copied project folder keeps working), absolute otherwise.
std::string storePath(const fs::path& p, const fs::path& dir) {
  const fs::path abs = fs::absolute(p).lexically_normal();
  if (abs.root_name() != dir.root_name()) return abs.generic_string();
  const fs::path rel = abs.lexically_relative(dir);
  if (rel.empty()) return abs.generic_string();
  return rel.generic_string();
}

fs::path resolvePath(const std::string& stored, const fs::path& dir) {
  const fs::path p(stored);
  if (p.is_absolute()) return p.lexically_normal();
  return (dir / p).lexically_normal();
}

// Reads the known members of one JSON object and leaves the unknown ones in `rest`.
class ObjectReader {
 public:
  ObjectReader(const json& obj, std::string field, const std::string& where)
      : obj_(obj), field_(std::move(field)), where_(where) {}

  [[noreturn]] void fail(const std::string& sub, const std::string& what) const {
    throw InputError(where_, qualified(sub) + " " + what);
  }

  std::string qualified(const std::string& sub) const {
    return field_.empty() ? sub : field_ + "." + sub;
  }

  const json* take(const std::string& key) {
    rest_.erase(key);
    const auto it = obj_.find(key);
    return it == obj_.end() ? nullptr : &*it;
  }

  std::string string(const std::string& key) {
    const json* v = take(key);
    if (!v || v->is_null()) return {};
    if (!v->is_string()) fail(key, "must be a string");
    return v->get<std::string>();
  }

  fs::path path(const std::string& key, const fs::path& dir) {
    const std::string s = string(key);
    return s.empty() ? fs::path() : resolvePath(s, dir);
  }

  json object(const std::string& key) {
    const json* v = take(key);
    if (!v || v->is_null()) return json::object();
    if (!v->is_object()) fail(key, "must be an object");
    return *v;
  }

  json rest() const { return rest_; }

 private:
  const json& obj_;
  std::string field_;
  const std::string& where_;
  json rest_ = obj_.is_object() ? obj_ : json::object();
};

std::pair<int, int> lineColumn(const std::string& text, std::size_t byte) {
  int line = 1, col = 1;
  // nlohmann's byte is the 1-based position of the last character read.
  const std::size_t end = std::min(byte > 0 ? byte - 1 : 0, text.size());
  for (std::size_t i = 0; i < end; ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return {line, col};
}

// Merges the known fields back into what was kept of an object (unknown keys stay first).
void putNonEmpty(json& obj, const char* key, const std::string& value) {
  if (value.empty()) {
    obj.erase(key);
  } else {
    obj[key] = value;
  }
}

}  // namespace

Project Project::fromJson(const json& j, const fs::path& projectFile) {
  const std::string where = projectFile.string();
  if (!j.is_object() || !j.contains("facadelab") || !j["facadelab"].is_object())
    throw InputError(where, "not a facadelab project (no \"facadelab\" header object)");
  const json& header = j["facadelab"];
  if (!header.contains("schema") || !header["schema"].is_number_integer())
    throw InputError(where, "facadelab.schema must be an integer");
  const auto schema = header["schema"].get<std::int64_t>();
  if (schema > kProjectSchemaVersion)
    throw InputError(where, "written by a newer facadelab (schema " + std::to_string(schema) +
                                " > " + std::to_string(kProjectSchemaVersion) +
                                "); not opened, file left untouched");
  if (schema < 1) throw InputError(where, "facadelab.schema must be >= 1");

  const fs::path dir = projectDir(projectFile);
  Project p;
  ObjectReader top(j, "", where);
  ObjectReader head(*top.take("facadelab"), "facadelab", where);
  head.take("schema");
  p.name = top.string("name");

  json extra = json::object();
  auto keep = [&extra](const char* key, const json& rest) {
    if (!rest.empty()) extra[key] = rest;
  };
  keep("facadelab", head.rest());

  const json seq = top.object("sequence");
  ObjectReader s(seq, "sequence", where);
  p.sequence_folder = s.path("folder", dir);
  if (const json* files = s.take("files"); files && !files->is_null()) {
    if (!files->is_array()) s.fail("files", "must be an array of strings");
    for (std::size_t i = 0; i < files->size(); ++i) {
      const json& f = (*files)[i];
      if (!f.is_string()) s.fail("files[" + std::to_string(i) + "]", "must be a string");
      p.sequence_files.push_back(resolvePath(f.get<std::string>(), dir));
    }
  }
  keep("sequence", s.rest());

  const json facade = top.object("facade");
  ObjectReader f(facade, "facade", where);
  p.facade_image = f.path("image", dir);
  keep("facade", f.rest());

  const json aerial = top.object("aerial");
  ObjectReader a(aerial, "aerial", where);
  p.aerial_image = a.path("image", dir);
  p.footprints = a.path("footprints", dir);
  p.gps_track = a.path("gps", dir);
  keep("aerial", a.rest());

  const json model = top.object("model");
  ObjectReader mr(model, "model", where);
  if (const json* v = mr.take("show_median"); v && !v->is_null()) {
    if (!v->is_boolean()) mr.fail("show_median", "must be true or false");
    p.model_show_median = v->get<bool>();
  }
  if (const json* list = mr.take("textures"); list && !list->is_null()) {
    if (!list->is_array()) mr.fail("textures", "must be an array of objects");
    for (std::size_t i = 0; i < list->size(); ++i) {
      const std::string field = "model.textures[" + std::to_string(i) + "]";
      const json& e = (*list)[i];
      if (!e.is_object()) throw InputError(where, field + " must be an object");
      ObjectReader t(e, field, where);
      ProjectModelTexture mt;
      mt.building = t.string("building");
      auto integer = [&t](const char* key, int& out, bool required) {
        const json* v = t.take(key);
        if (!v || v->is_null()) {
          if (required) t.fail(key, "is missing");
          return;
        }
        if (!v->is_number_integer() || v->get<std::int64_t>() < 0 || v->get<std::int64_t>() > 1000000)
          t.fail(key, "must be an integer >= 0");
        out = static_cast<int>(v->get<std::int64_t>());
      };
      integer("building_index", mt.building_index, mt.building.empty());
      integer("facade", mt.facade, true);
      mt.source = t.string("source");
      if (mt.source.empty()) mt.source = "file";
      if (mt.source != "file" && mt.source != "sequence")
        t.fail("source", "must be \"file\" or \"sequence\"");
      mt.clean = t.path("clean", dir);
      mt.median = t.path("median", dir);
      if (mt.source == "file" && mt.clean.empty() && mt.median.empty())
        t.fail("clean", "is missing (a file texture needs \"clean\" or \"median\")");
      if (const json* c = t.take("corners"); c && !c->is_null()) {
        if (!c->is_array() || (!c->empty() && c->size() != 4))
          t.fail("corners", "must be 4 [x, y] points");
        for (std::size_t k = 0; k < c->size(); ++k) {
          const json& pt = (*c)[k];
          if (!pt.is_array() || pt.size() != 2 || !pt[0].is_number() || !pt[1].is_number())
            t.fail("corners[" + std::to_string(k) + "]", "must be an [x, y] pair of numbers");
          mt.corners.push_back({pt[0].get<double>(), pt[1].get<double>()});
        }
      }
      p.model_textures.push_back(std::move(mt));
    }
  }
  keep("model", mr.rest());

  p.options = top.object("options");
  p.corrections = top.object("corrections");
  const json unknownTop = top.rest();  // named: items() must not outlive its json
  for (const auto& [key, value] : unknownTop.items()) extra[key] = value;
  p.extra = std::move(extra);
  return p;
}

json Project::toJson(const fs::path& projectFile) const {
  const fs::path dir = projectDir(projectFile);
  // Start from what this version did not interpret, so unknown members survive verbatim,
  // then lay the known fields over it.
  json j = extra.is_object() ? extra : json::object();
  auto section = [&j](const char* key) -> json& {
    if (!j.contains(key) || !j[key].is_object()) j[key] = json::object();
    return j[key];
  };
  json& head = section("facadelab");
  head["schema"] = kProjectSchemaVersion;
  putNonEmpty(j, "name", name);

  json& seq = section("sequence");
  putNonEmpty(seq, "folder", sequence_folder.empty() ? "" : storePath(sequence_folder, dir));
  if (sequence_files.empty()) {
    seq.erase("files");
  } else {
    json files = json::array();
    for (const fs::path& f : sequence_files) files.push_back(storePath(f, dir));
    seq["files"] = std::move(files);
  }
  json& facade = section("facade");
  putNonEmpty(facade, "image", facade_image.empty() ? "" : storePath(facade_image, dir));
  json& aerial = section("aerial");
  putNonEmpty(aerial, "image", aerial_image.empty() ? "" : storePath(aerial_image, dir));
  putNonEmpty(aerial, "footprints", footprints.empty() ? "" : storePath(footprints, dir));
  putNonEmpty(aerial, "gps", gps_track.empty() ? "" : storePath(gps_track, dir));
  j["options"] = options.is_object() ? options : json::object();
  j["corrections"] = corrections.is_object() ? corrections : json::object();
  if (!model_textures.empty() || model_show_median || j.contains("model")) {
    json& model = section("model");
    model["show_median"] = model_show_median;
    json list = json::array();
    for (const ProjectModelTexture& t : model_textures) {
      json e = json::object();
      if (!t.building.empty()) e["building"] = t.building;
      e["building_index"] = t.building_index;
      e["facade"] = t.facade;
      e["source"] = t.source;
      if (!t.clean.empty()) e["clean"] = storePath(t.clean, dir);
      if (!t.median.empty()) e["median"] = storePath(t.median, dir);
      if (!t.corners.empty()) {
        json c = json::array();
        for (const auto& pt : t.corners) c.push_back({pt[0], pt[1]});
        e["corners"] = std::move(c);
      }
      list.push_back(std::move(e));
    }
    model["textures"] = std::move(list);
  }
  return j;
}

Project Project::load(const fs::path& path, const fs::path& pathsRelativeTo) {
  const std::string where = path.string();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(where, "project file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(where, "is a folder, not a project file");
  std::string text;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(where, "cannot open project file for reading");
    text.assign((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw InputError(where, "read error");
  }
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    throw InputError(where, "project file is empty");
  checkJsonDepth(text, where);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    std::string reason = e.what();
    const std::size_t colon = reason.find(": ", reason.find("parse error"));
    if (colon != std::string::npos) reason = reason.substr(colon + 2);
    const auto [line, col] = lineColumn(text, e.byte);
    throw InputError(where, "not valid JSON at line " + std::to_string(line) + ", column " +
                                std::to_string(col) + ": " + reason);
  } catch (const json::exception& e) {
    // E.g. out_of_range 406 for a number like 1e400 (found by tests/fuzz).
    throw InputError(where, std::string("not valid JSON: ") + e.what());
  }
  return fromJson(j, pathsRelativeTo.empty() ? path : pathsRelativeTo);
}

void Project::save(const fs::path& path) const {
  atomicWriteFile(path, toJson(path).dump(2) + "\n", /*keepBackup=*/true);
}

}  // namespace fl::io
