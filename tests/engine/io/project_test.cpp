#include "engine/io/project.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "engine/core/error.h"
#include "tests/engine/test_util.h"

namespace fs = std::filesystem;
using fl::InputError;
using fl::io::Project;
using fl::test::errorOf;
using fl::test::readText;
using fl::test::TempDir;
using fl::test::writeText;
using nlohmann::json;

namespace {

Project sampleProject(const fs::path& root) {
  Project p;
  p.name = "Main street";
  p.sequence_folder = root / "frames";
  p.sequence_files = {root / "frames" / "frame_1.png", root / "frames" / "frame_2.png"};
  p.facade_image = root / "facade" / "front.png";
  p.aerial_image = root / "aerial.tif";
  p.footprints = root / "gis" / "footprints.geojson";
  p.gps_track = root / "gis" / "track.gpx";
  p.options = {{"mosaic", {{"mad_threshold", 2.5}, {"reference", "middle"}}}};
  p.corrections = {{"sequence", {{"mask_strokes", json::array({json::array({1, 2, 3})})}}}};
  return p;
}

// The error of loading project file `f` with `text` in it.
std::string loadError(const fs::path& f, const std::string& text) {
  writeText(f, text);
  return errorOf<InputError>([&] { Project::load(f); });
}

}  // namespace

TEST(Project, SaveLoadRoundTripsWithRelativePaths) {
  TempDir dir;
  const fs::path file = dir / "proj" / "street.facadelab";
  const Project p = sampleProject(dir / "proj");
  p.save(file);
  const json j = json::parse(readText(file));
  EXPECT_EQ(j["facadelab"]["schema"], fl::io::kProjectSchemaVersion);
  EXPECT_EQ(j["sequence"]["folder"], "frames");
  EXPECT_EQ(j["sequence"]["files"][1], "frames/frame_2.png");
  EXPECT_EQ(j["aerial"]["gps"], "gis/track.gpx");

  const Project q = Project::load(file);
  EXPECT_EQ(q.name, p.name);
  EXPECT_EQ(q.sequence_folder, p.sequence_folder);
  EXPECT_EQ(q.sequence_files, p.sequence_files);
  EXPECT_EQ(q.facade_image, p.facade_image);
  EXPECT_EQ(q.aerial_image, p.aerial_image);
  EXPECT_EQ(q.footprints, p.footprints);
  EXPECT_EQ(q.gps_track, p.gps_track);
  EXPECT_EQ(q.options, p.options);
  EXPECT_EQ(q.corrections, p.corrections);
  EXPECT_TRUE(q.sequence_folder.is_absolute());
}

TEST(Project, PathsFollowAMovedProjectFolderAndOutsidePathsClimb) {
  TempDir dir;
  Project p = sampleProject(dir / "a" / "proj");
  p.aerial_image = dir / "shared" / "ortho.tif";  // outside the project folder
  p.save(dir / "a" / "proj" / "p.facadelab");
  EXPECT_EQ(json::parse(readText(dir / "a" / "proj" / "p.facadelab"))["aerial"]["image"],
            "../../shared/ortho.tif");
  fs::create_directories(dir / "b");
  fs::rename(dir / "a" / "proj", dir / "b" / "moved");
  const Project q = Project::load(dir / "b" / "moved" / "p.facadelab");
  EXPECT_EQ(q.sequence_folder, dir / "b" / "moved" / "frames");
  EXPECT_EQ(q.gps_track, dir / "b" / "moved" / "gis" / "track.gpx");
  EXPECT_EQ(q.aerial_image, (dir / "b" / "moved" / ".." / ".." / "shared" / "ortho.tif").lexically_normal());
}

TEST(Project, UnknownFieldsArePreservedVerbatim) {
  TempDir dir;
  const fs::path file = dir / "p.facadelab";
  writeText(file, R"({
    "facadelab": {"schema": 1, "written_by": "facadelab 0.9"},
    "name": "x",
    "sequence": {"folder": "frames", "frame_rate": 29.97, "notes": ["keep", {"me": true}]},
    "aerial": {"gps": "t.gpx", "gps_offset_s": -1.5},
    "future_workspace": {"lidar": "scan.laz", "deep": [1, [2, [3]]]},
    "options": {"unknown_module": {"x": 1}},
    "corrections": {"facade": {"pinned": [[0, 1]]}}
  })");
  Project p = Project::load(file);
  EXPECT_EQ(p.sequence_folder, dir / "frames");
  EXPECT_EQ(p.extra["future_workspace"]["deep"], json::parse("[1, [2, [3]]]"));
  EXPECT_EQ(p.extra["sequence"]["frame_rate"], 29.97);
  EXPECT_FALSE(p.extra["sequence"].contains("folder"));  // interpreted fields are not extra
  p.name = "renamed";
  p.save(file);
  const json j = json::parse(readText(file));
  EXPECT_EQ(j["name"], "renamed");
  EXPECT_EQ(j["facadelab"]["written_by"], "facadelab 0.9");
  EXPECT_EQ(j["sequence"]["frame_rate"], 29.97);
  EXPECT_EQ(j["sequence"]["notes"], json::parse(R"(["keep", {"me": true}])"));
  EXPECT_EQ(j["sequence"]["folder"], "frames");
  EXPECT_EQ(j["aerial"]["gps_offset_s"], -1.5);
  EXPECT_EQ(j["future_workspace"], json::parse(R"({"lidar": "scan.laz", "deep": [1, [2, [3]]]})"));
  EXPECT_EQ(j["options"]["unknown_module"]["x"], 1);
  EXPECT_EQ(j["corrections"]["facade"]["pinned"], json::parse("[[0, 1]]"));
}

TEST(Project, SaveKeepsThePreviousVersionAsBackup) {
  TempDir dir;
  const fs::path file = dir / "p.facadelab";
  Project p = sampleProject(dir.path());
  p.save(file);
  const std::string first = readText(file);
  p.name = "second";
  p.save(file);
  EXPECT_EQ(readText(fs::path(file.string() + "~")), first);
  EXPECT_EQ(Project::load(file).name, "second");
}

TEST(Project, FailedSaveLeavesTheOldFileIntact) {
  TempDir dir;
  // The temp file beside the target gets a longer name than the target; with a 240-char name
  // it exceeds NAME_MAX, so the save fails after the target exists (works as root, unlike a
  // read-only folder).
  const fs::path file = dir / (std::string(240, 'p') + ".facadelab");
  const std::string old = R"({"facadelab": {"schema": 1}, "name": "old"})";
  writeText(file, old);
  Project p = sampleProject(dir.path());
  EXPECT_THROW(p.save(file), fl::Error);
  EXPECT_EQ(readText(file), old);
  EXPECT_EQ(Project::load(file).name, "old");

  if (::geteuid() != 0) {  // permissions do not bind root
    const fs::path ro = dir / "ro";
    writeText(ro / "p.facadelab", old);
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    const std::string msg = errorOf<fl::Error>([&] { p.save(ro / "p.facadelab"); });
    fs::permissions(ro, fs::perms::owner_all);
    EXPECT_NE(msg.find("p.facadelab"), std::string::npos) << msg;
    EXPECT_EQ(readText(ro / "p.facadelab"), old);
  }
}

TEST(Project, LoadNeverModifiesTheFile) {
  TempDir dir;
  const fs::path good = dir / "good.facadelab";
  const fs::path newer = dir / "newer.facadelab";
  sampleProject(dir.path()).save(good);
  writeText(newer, R"({"facadelab": {"schema": 3}, "name": "from the future"})");
  for (const fs::path& f : {good, newer}) {
    const std::string before = readText(f);
    const auto mtime = fs::last_write_time(f);
    try {
      Project::load(f);
    } catch (const InputError&) {
    }
    EXPECT_EQ(readText(f), before) << f;
    EXPECT_EQ(fs::last_write_time(f), mtime) << f;
    EXPECT_FALSE(fs::exists(f.string() + "~")) << f;
  }
}

TEST(Project, NewerSchemaIsRefused) {
  TempDir dir;
  const fs::path f = dir / "newer.facadelab";
  writeText(f, R"({"facadelab": {"schema": 3}})");
  EXPECT_EQ(errorOf<InputError>([&] { Project::load(f); }),
            f.string() + ": written by a newer facadelab (schema 3 > 1); not opened, file left untouched");
}

TEST(Project, MalformedFilesNameFileLineAndField) {
  TempDir dir;
  const fs::path f = dir / "bad.facadelab";
  std::string msg = loadError(f, "{\n  \"facadelab\": {\"schema\": 1},\n  \"name\": oops\n}");
  EXPECT_NE(msg.find(f.string() + ": not valid JSON at line 3, column "), std::string::npos) << msg;
  msg = loadError(f, "");
  EXPECT_NE(msg.find("empty"), std::string::npos) << msg;
  msg = loadError(f, R"({"type": "FeatureCollection", "features": []})");
  EXPECT_EQ(msg, f.string() + ": not a facadelab project (no \"facadelab\" header object)");
  msg = loadError(f, R"({"facadelab": {"schema": "one"}})");
  EXPECT_EQ(msg, f.string() + ": facadelab.schema must be an integer");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "sequence": {"files": ["a.png", "b.png", 3]}})");
  EXPECT_EQ(msg, f.string() + ": sequence.files[2] must be a string");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "sequence": {"files": "a.png"}})");
  EXPECT_EQ(msg, f.string() + ": sequence.files must be an array of strings");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "aerial": {"footprints": 12}})");
  EXPECT_EQ(msg, f.string() + ": aerial.footprints must be a string");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "name": ["x"]})");
  EXPECT_EQ(msg, f.string() + ": name must be a string");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "options": [1]})");
  EXPECT_EQ(msg, f.string() + ": options must be an object");
  msg = errorOf<InputError>([&] { Project::load(dir / "missing.facadelab"); });
  EXPECT_NE(msg.find("missing.facadelab"), std::string::npos) << msg;
}

// The 3D model's facade texture assignments (files relative to the project, the
// facade's 4 corners on the texture, the median/clean toggle) survive a save and a load.
TEST(Project, ModelTexturesRoundTripWithRelativePathsAndCorners) {
  TempDir dir;
  const fs::path file = dir / "proj" / "campus.facadelab";
  Project p;
  p.model_show_median = true;
  fl::io::ProjectModelTexture a;
  a.building = "A";
  a.building_index = 0;
  a.facade = 2;
  a.clean = dir / "proj" / "tex" / "a2_clean.png";
  a.median = dir / "proj" / "tex" / "a2_median.png";
  a.corners = {{{10.5, 4}}, {{300, 6}}, {{298, 200.25}}, {{12, 199}}};
  fl::io::ProjectModelTexture s;
  s.building_index = 3;
  s.facade = 0;
  s.source = "sequence";
  p.model_textures = {a, s};
  p.save(file);
  const json j = json::parse(readText(file));
  EXPECT_EQ(j["model"]["textures"][0]["clean"], "tex/a2_clean.png");
  EXPECT_EQ(j["model"]["textures"][0]["corners"][2][1], 200.25);
  EXPECT_EQ(j["model"]["show_median"], true);

  const Project q = Project::load(file);
  ASSERT_EQ(q.model_textures.size(), 2U);
  EXPECT_TRUE(q.model_show_median);
  EXPECT_EQ(q.model_textures[0].building, "A");
  EXPECT_EQ(q.model_textures[0].facade, 2);
  EXPECT_EQ(q.model_textures[0].clean, a.clean);
  EXPECT_EQ(q.model_textures[0].median, a.median);
  EXPECT_EQ(q.model_textures[0].corners, a.corners);
  EXPECT_EQ(q.model_textures[1].source, "sequence");
  EXPECT_EQ(q.model_textures[1].building_index, 3);
  EXPECT_TRUE(q.model_textures[1].clean.empty());
  EXPECT_TRUE(q.model_textures[1].corners.empty());
}

TEST(Project, MalformedModelTexturesNameTheField) {
  TempDir dir;
  const fs::path f = dir / "bad.facadelab";
  std::string msg = loadError(f, R"({"facadelab": {"schema": 1}, "model": {"textures": [{"building": "A", "clean": "a.png"}]}})");
  EXPECT_EQ(msg, f.string() + ": model.textures[0].facade is missing");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "model": {"textures": [{"building": "A", "facade": 1, "clean": "a.png", "corners": [[0, 0], [1, 0], [1, 1]]}]}})");
  EXPECT_EQ(msg, f.string() + ": model.textures[0].corners must be 4 [x, y] points");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "model": {"textures": [{"building": "A", "facade": -1, "clean": "a.png"}]}})");
  EXPECT_EQ(msg, f.string() + ": model.textures[0].facade must be an integer >= 0");
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "model": {"textures": [{"building": "A", "facade": 0}]}})");
  EXPECT_NE(msg.find("model.textures[0].clean is missing"), std::string::npos) << msg;
  msg = loadError(f, R"({"facadelab": {"schema": 1}, "model": {"show_median": "yes"}})");
  EXPECT_EQ(msg, f.string() + ": model.show_median must be true or false");
}
