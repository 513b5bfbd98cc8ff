#include "engine/io/image_io.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "engine/core/error.h"
#include "tests/engine/test_util.h"

namespace fs = std::filesystem;
using fl::InputError;
using fl::test::errorOf;
using fl::test::TempDir;
using fl::test::readText;
using fl::test::writeText;

namespace {

// A small image whose pixels differ everywhere, so a wrong channel order or scale shows.
cv::Mat gradient(int w, int h, int type) {
  cv::Mat m(h, w, type);
  const int ch = m.channels();
  const double top = CV_MAT_DEPTH(type) == CV_16U ? 65535.0 : CV_MAT_DEPTH(type) == CV_32F ? 1.0 : 255.0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < ch; ++c) {
        const double v = top * ((x * 7 + y * 13 + c * 31) % 97) / 96.0;
        switch (CV_MAT_DEPTH(type)) {
          case CV_8U: m.ptr<uchar>(y)[x * ch + c] = cv::saturate_cast<uchar>(v); break;
          case CV_16U: m.ptr<ushort>(y)[x * ch + c] = cv::saturate_cast<ushort>(v); break;
          default: m.ptr<float>(y)[x * ch + c] = static_cast<float>(v); break;
        }
      }
    }
  }
  return m;
}

double maxDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

}  // namespace

TEST(ImageIo, Png8BitColourRoundTripsExactly) {
  TempDir dir;
  const cv::Mat img = gradient(40, 30, CV_8UC3);
  fl::io::writeImage(dir / "a.png", img);
  const cv::Mat back = fl::io::loadImage(dir / "a.png");
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(maxDiff(img, back), 0.0);
}

TEST(ImageIo, GrayIsNormalisedToBgr) {
  TempDir dir;
  const cv::Mat gray = gradient(32, 20, CV_8UC1);
  fl::io::writeImage(dir / "g.png", gray);
  const cv::Mat back = fl::io::loadImage(dir / "g.png");
  ASSERT_EQ(back.type(), CV_8UC3);
  std::vector<cv::Mat> ch;
  cv::split(back, ch);
  for (const cv::Mat& c : ch) EXPECT_EQ(maxDiff(c, gray), 0.0);
}

TEST(ImageIo, AlphaIsDroppedAndColourKept) {
  TempDir dir;
  const cv::Mat bgra = gradient(24, 24, CV_8UC4);
  fl::io::writeImage(dir / "a.png", bgra);
  EXPECT_EQ(fl::io::loadImageRaw(dir / "a.png").type(), CV_8UC4);
  const cv::Mat back = fl::io::loadImage(dir / "a.png");
  ASSERT_EQ(back.type(), CV_8UC3);
  cv::Mat bgr;
  cv::cvtColor(bgra, bgr, cv::COLOR_BGRA2BGR);
  EXPECT_EQ(maxDiff(back, bgr), 0.0);
}

TEST(ImageIo, SixteenBitIsScaledBy257) {
  TempDir dir;
  const cv::Mat img16 = gradient(20, 18, CV_16UC3);
  fl::io::writeImage(dir / "w.png", img16);
  const cv::Mat raw = fl::io::loadImageRaw(dir / "w.png");
  ASSERT_EQ(raw.type(), CV_16UC3);
  EXPECT_EQ(maxDiff(raw, img16), 0.0);
  const cv::Mat back = fl::io::loadImage(dir / "w.png");
  ASSERT_EQ(back.type(), CV_8UC3);
  cv::Mat expected;
  img16.convertTo(expected, CV_8U, 1.0 / 257.0);
  EXPECT_EQ(maxDiff(back, expected), 0.0);
  EXPECT_EQ(back.at<cv::Vec3b>(0, 0)[0], 0);
}

TEST(ImageIo, FloatTiffRoundTripsExactly) {
  TempDir dir;
  const cv::Mat f = gradient(17, 11, CV_32FC1);
  fl::io::writeImage(dir / "f.tif", f);
  const cv::Mat raw = fl::io::loadImageRaw(dir / "f.tif");
  ASSERT_EQ(raw.type(), CV_32FC1);
  EXPECT_EQ(maxDiff(raw, f), 0.0);
  const cv::Mat f3 = gradient(16, 16, CV_32FC3);
  fl::io::writeImage(dir / "f3.tiff", f3);
  EXPECT_EQ(maxDiff(fl::io::loadImageRaw(dir / "f3.tiff"), f3), 0.0);
  // Normalised load treats float as [0, 1].
  const cv::Mat back = fl::io::loadImage(dir / "f.tif");
  EXPECT_EQ(back.type(), CV_8UC3);
  EXPECT_NEAR(back.at<cv::Vec3b>(5, 5)[1], f.at<float>(5, 5) * 255.0, 0.51);
}

TEST(ImageIo, JpegWritesAndReads) {
  TempDir dir;
  cv::Mat img(48, 64, CV_8UC3);
  for (int y = 0; y < 48; ++y)  // smooth, so JPEG's loss stays small
    for (int x = 0; x < 64; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(x * 3, y * 4, 128);
  fl::io::writeImage(dir / "x.jpg", img);
  const cv::Mat back = fl::io::loadImage(dir / "x.jpg");
  ASSERT_EQ(back.size(), img.size());
  EXPECT_LT(cv::norm(back, img, cv::NORM_L1) / static_cast<double>(img.total() * 3), 3.0);
}

TEST(ImageIo, WriteRejectsWhatTheFormatCannotHold) {
  TempDir dir;
  const fs::path png = dir / "f.png";
  EXPECT_NE(errorOf<InputError>([&] { fl::io::writeImage(png, gradient(8, 8, CV_32FC1)); })
                .find(png.string()),
            std::string::npos);
  EXPECT_NE(errorOf<InputError>([&] { fl::io::writeImage(dir / "x.gif", gradient(8, 8, CV_8UC3)); })
                .find("x.gif"),
            std::string::npos);
  EXPECT_NE(errorOf<InputError>([&] { fl::io::writeImage(dir / "e.png", cv::Mat()); }).find("e.png"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(png));
}

TEST(ImageIo, WriteReplacesAtomicallyAndLeavesNoTempFiles) {
  TempDir dir;
  fl::io::writeImage(dir / "a.png", gradient(16, 16, CV_8UC3));
  fl::io::writeImage(dir / "a.png", cv::Mat(16, 16, CV_8UC3, cv::Scalar(1, 2, 3)));
  EXPECT_EQ(fl::io::loadImage(dir / "a.png").at<cv::Vec3b>(3, 3), cv::Vec3b(1, 2, 3));
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) {
    (void)e;
    ++n;
  }
  EXPECT_EQ(n, 1);
}

TEST(ImageIo, TruncatedPngIsRejectedNamingTheFile) {
  TempDir dir;
  fl::io::writeImage(dir / "full.png", gradient(64, 64, CV_8UC3));
  const std::string bytes = readText(dir / "full.png");
  const fs::path cut = dir / "cut.png";
  writeText(cut, bytes.substr(0, bytes.size() * 2 / 3));
  const std::string msg = errorOf<InputError>([&] { fl::io::loadImage(cut); });
  EXPECT_NE(msg.find(cut.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("truncated or corrupt PNG"), std::string::npos) << msg;
  // Cut just before IEND: the pixel data is all there but the file is still incomplete.
  writeText(cut, bytes.substr(0, bytes.size() - 12));
  EXPECT_NE(errorOf<InputError>([&] { fl::io::loadImage(cut); }).find("cut.png"), std::string::npos);
}

TEST(ImageIo, TruncatedJpegIsRejected) {
  TempDir dir;
  fl::io::writeImage(dir / "full.jpg", gradient(64, 64, CV_8UC3));
  const std::string bytes = readText(dir / "full.jpg");
  writeText(dir / "cut.jpg", bytes.substr(0, bytes.size() / 2));
  const std::string msg = errorOf<InputError>([&] { fl::io::loadImage(dir / "cut.jpg"); });
  EXPECT_NE(msg.find("cut.jpg"), std::string::npos) << msg;
  EXPECT_NE(msg.find("JPEG"), std::string::npos) << msg;
}

TEST(ImageIo, TextFileNamedJpgIsRejected) {
  TempDir dir;
  writeText(dir / "notes.jpg", "these are my holiday notes, not a picture\n");
  const std::string msg = errorOf<InputError>([&] { fl::io::loadImage(dir / "notes.jpg"); });
  EXPECT_NE(msg.find((dir / "notes.jpg").string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("not a readable image"), std::string::npos) << msg;
}

TEST(ImageIo, MissingAndEmptyFilesAreRejected) {
  TempDir dir;
  std::string msg = errorOf<InputError>([&] { fl::io::loadImage(dir / "nope.png"); });
  EXPECT_NE(msg.find("nope.png"), std::string::npos);
  EXPECT_NE(msg.find("does not exist"), std::string::npos);
  writeText(dir / "empty.png", "");
  msg = errorOf<InputError>([&] { fl::io::loadImage(dir / "empty.png"); });
  EXPECT_NE(msg.find("empty.png"), std::string::npos);
  EXPECT_NE(msg.find("empty"), std::string::npos);
}

TEST(ImageIo, DecompressionBombHeaderIsRefusedBeforeDecoding) {
  TempDir dir;
  // A real 64x64 PNG whose IHDR is patched to claim 100000 x 100000 (CRC left stale: the
  // size check must fire before libpng ever sees the file).
  fl::io::writeImage(dir / "ok.png", gradient(64, 64, CV_8UC3));
  std::string bytes = readText(dir / "ok.png");
  const unsigned char big[4] = {0x00, 0x01, 0x86, 0xA0};  // 100000
  for (int i = 0; i < 4; ++i) {
    bytes[16 + i] = static_cast<char>(big[i]);
    bytes[20 + i] = static_cast<char>(big[i]);
  }
  writeText(dir / "bomb.png", bytes);
  const std::string msg = errorOf<InputError>([&] { fl::io::loadImage(dir / "bomb.png"); });
  EXPECT_NE(msg.find("bomb.png"), std::string::npos) << msg;
  EXPECT_NE(msg.find("100000x100000"), std::string::npos) << msg;
  // 4294967295 x 4294967295 would overflow a 64-bit pixel count.
  for (int i = 16; i < 24; ++i) bytes[i] = static_cast<char>(0xFF);
  writeText(dir / "huge.png", bytes);
  EXPECT_NE(errorOf<InputError>([&] { fl::io::loadImage(dir / "huge.png"); })
                .find("4294967295x4294967295"),
            std::string::npos);
  // The limit is an option: a small limit refuses a small real image too.
  fl::io::ImageLoadOptions opt;
  opt.max_pixels = 1000;
  EXPECT_NE(errorOf<InputError>([&] { fl::io::loadImage(dir / "ok.png", opt); }).find("64x64"),
            std::string::npos);
  opt.max_pixels = 0;
  EXPECT_THROW(opt.Check(), fl::OptionError);
}

TEST(ImageIo, JpegAndBmpBombHeadersAreRefused) {
  TempDir dir;
  fl::io::writeImage(dir / "ok.jpg", gradient(32, 32, CV_8UC3));
  std::string bytes = readText(dir / "ok.jpg");
  // Find SOF0 (FF C0) and patch height/width to 60000 x 60000.
  const std::size_t sof = bytes.find("\xFF\xC0");
  ASSERT_NE(sof, std::string::npos);
  bytes[sof + 5] = static_cast<char>(0xEA);
  bytes[sof + 6] = static_cast<char>(0x60);
  bytes[sof + 7] = static_cast<char>(0xEA);
  bytes[sof + 8] = static_cast<char>(0x60);
  writeText(dir / "bomb.jpg", bytes);
  std::string msg = errorOf<InputError>([&] { fl::io::loadImage(dir / "bomb.jpg"); });
  EXPECT_NE(msg.find("bomb.jpg"), std::string::npos) << msg;
  EXPECT_NE(msg.find("60000x60000"), std::string::npos) << msg;

  cv::Mat small = gradient(20, 20, CV_8UC3);
  std::vector<uchar> bmp;
  ASSERT_TRUE(cv::imencode(".bmp", small, bmp));
  const std::int32_t big = 50000;
  std::memcpy(bmp.data() + 18, &big, 4);  // little-endian host assumed (x86/arm64)
  std::memcpy(bmp.data() + 22, &big, 4);
  writeText(dir / "bomb.bmp", std::string(bmp.begin(), bmp.end()));
  msg = errorOf<InputError>([&] { fl::io::loadImage(dir / "bomb.bmp"); });
  EXPECT_NE(msg.find("50000x50000"), std::string::npos) << msg;
}

TEST(NaturalSort, DigitsCompareByValueAndCaseIsIgnored) {
  using fl::io::naturalLess;
  EXPECT_TRUE(naturalLess("frame_2.png", "frame_10.png"));
  EXPECT_FALSE(naturalLess("frame_10.png", "frame_2.png"));
  EXPECT_TRUE(naturalLess("Frame_2.png", "frame_10.png"));
  EXPECT_TRUE(naturalLess("frame_9.png", "FRAME_10.png"));
  EXPECT_TRUE(naturalLess("a.png", "B.png"));
  EXPECT_TRUE(naturalLess("img1", "img1a"));
  EXPECT_TRUE(naturalLess("x99999999999999999999", "x100000000000000000000"));
  // Strict weak order: irreflexive, and equal-looking names still ordered one way only.
  EXPECT_FALSE(naturalLess("frame_2", "frame_2"));
  EXPECT_NE(naturalLess("frame_02", "frame_2"), naturalLess("frame_2", "frame_02"));
}

TEST(ImageSequence, FolderIsListedNaturallyIgnoringHiddenAndNonImages) {
  TempDir dir;
  const fs::path f = dir / "frames";
  for (int i : {10, 2, 1, 33}) {
    fl::io::writeImage(f / ("frame_" + std::to_string(i) + ".png"),
                       cv::Mat(20, 20, CV_8UC3, cv::Scalar(i, i, i)));
  }
  fl::io::writeImage(f / "Frame_5.PNG", cv::Mat(20, 20, CV_8UC3, cv::Scalar(5, 5, 5)));
  writeText(f / ".hidden.png", "junk");
  writeText(f / "notes.txt", "junk");
  fs::create_directories(f / "sub.png");
  const auto files = fl::io::listImageFiles(f);
  std::vector<std::string> names;
  for (const auto& p : files) names.push_back(p.filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{"frame_1.png", "frame_2.png", "Frame_5.PNG",
                                             "frame_10.png", "frame_33.png"}));
  const fl::io::ImageSequence seq = fl::io::loadSequence(fl::io::SequenceSource::fromPath(f));
  ASSERT_EQ(seq.frames.size(), 5u);
  EXPECT_EQ(seq.names[3], "frame_10.png");
  EXPECT_EQ(seq.frames[3].at<cv::Vec3b>(0, 0)[0], 10);
  EXPECT_EQ(seq.size(), cv::Size(20, 20));

  fl::io::SequenceSource limited = fl::io::SequenceSource::fromPath(f);
  limited.max_frames = 2;
  EXPECT_EQ(fl::io::loadSequence(limited).frames.size(), 2u);
}

TEST(ImageSequence, ExplicitFilesKeepTheirOrder) {
  TempDir dir;
  fl::io::SequenceSource s;
  s.kind = fl::io::SequenceSource::Kind::Files;
  for (int i : {3, 1, 2}) {
    const fs::path p = dir / ("f" + std::to_string(i) + ".png");
    fl::io::writeImage(p, cv::Mat(16, 16, CV_8UC1, cv::Scalar(i)));
    s.files.push_back(p);
  }
  const auto seq = fl::io::loadSequence(s);
  ASSERT_EQ(seq.frames.size(), 3u);
  EXPECT_EQ(seq.frames[0].at<cv::Vec3b>(0, 0)[2], 3);
  EXPECT_EQ(seq.names[0], "f3.png");
}

TEST(ImageSequence, MixedSizesNameTheFirstOffendingFrame) {
  TempDir dir;
  const fs::path f = dir / "frames";
  fl::io::writeImage(f / "frame_000.png", cv::Mat(24, 32, CV_8UC3, cv::Scalar::all(0)));
  fl::io::writeImage(f / "frame_001.png", cv::Mat(24, 32, CV_8UC3, cv::Scalar::all(0)));
  fl::io::writeImage(f / "frame_002.png", cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(0)));
  fl::io::writeImage(f / "frame_003.png", cv::Mat(20, 20, CV_8UC3, cv::Scalar::all(0)));
  const std::string msg =
      errorOf<InputError>([&] { fl::io::loadSequence(fl::io::SequenceSource::fromPath(f)); });
  EXPECT_NE(msg.find("frame 2 (frame_002.png) is 64x48 but frame 0 (frame_000.png) is 32x24"),
            std::string::npos)
      << msg;
  EXPECT_NE(msg.find((f / "frame_002.png").string()), std::string::npos) << msg;
}

TEST(ImageSequence, EmptyFolderNamesTheFolder) {
  TempDir dir;
  const fs::path f = dir / "empty_frames";
  fs::create_directories(f);
  writeText(f / "readme.txt", "no images here");
  const std::string msg =
      errorOf<InputError>([&] { fl::io::loadSequence(fl::io::SequenceSource::fromPath(f)); });
  EXPECT_NE(msg.find(f.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("no image file"), std::string::npos) << msg;
  EXPECT_NE(errorOf<InputError>([&] { fl::io::listImageFiles(dir / "missing"); }).find("missing"),
            std::string::npos);
}

TEST(ImageSequence, OneFrameIsNotASequence) {
  TempDir dir;
  const fs::path f = dir / "one";
  fl::io::writeImage(f / "a.png", cv::Mat(20, 20, CV_8UC3, cv::Scalar::all(9)));
  const std::string msg =
      errorOf<InputError>([&] { fl::io::loadSequence(fl::io::SequenceSource::fromPath(f)); });
  EXPECT_NE(msg.find("needs at least 2 frames, found 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find(f.string()), std::string::npos) << msg;
}

TEST(ImageSequence, TinyFramesAreRejected) {
  TempDir dir;
  const fs::path f = dir / "tiny";
  fl::io::writeImage(f / "a.png", cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(9)));
  fl::io::writeImage(f / "b.png", cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(9)));
  const std::string msg =
      errorOf<InputError>([&] { fl::io::loadSequence(fl::io::SequenceSource::fromPath(f)); });
  EXPECT_NE(msg.find("frame 0 (a.png) is 1x1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("at least 16x16"), std::string::npos) << msg;
}

TEST(ImageSequence, CorruptFrameInAFolderNamesTheFile) {
  TempDir dir;
  const fs::path f = dir / "frames";
  fl::io::writeImage(f / "frame_0.png", cv::Mat(20, 20, CV_8UC3, cv::Scalar::all(9)));
  writeText(f / "frame_1.jpg", "not a jpeg");
  const std::string msg =
      errorOf<InputError>([&] { fl::io::loadSequence(fl::io::SequenceSource::fromPath(f)); });
  EXPECT_NE(msg.find("frame_1.jpg"), std::string::npos) << msg;
}

TEST(ImageSequence, FromPathClassifies) {
  TempDir dir;
  fs::create_directories(dir / "d");
  EXPECT_EQ(fl::io::SequenceSource::fromPath(dir / "d").kind, fl::io::SequenceSource::Kind::Folder);
  writeText(dir / "clip.MP4", "x");
  const auto v = fl::io::SequenceSource::fromPath(dir / "clip.MP4");
  EXPECT_EQ(v.kind, fl::io::SequenceSource::Kind::Video);
  EXPECT_EQ(v.video, dir / "clip.MP4");
  writeText(dir / "doc.pdf", "x");
  EXPECT_NE(errorOf<InputError>([&] { fl::io::SequenceSource::fromPath(dir / "doc.pdf"); })
                .find("doc.pdf"),
            std::string::npos);
  EXPECT_NE(errorOf<InputError>([&] { fl::io::SequenceSource::fromPath(dir / "gone"); })
                .find("gone"),
            std::string::npos);
}

TEST(ImageSequence, VideoFramesAreReadWithStride) {
  TempDir dir;
  const fs::path video = dir / "clip.avi";
  {
    cv::VideoWriter w(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0,
                      cv::Size(64, 48));
    if (!w.isOpened()) GTEST_SKIP() << "this OpenCV build cannot write MJPG/AVI";
    for (int i = 0; i < 9; ++i) w.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(i * 25)));
  }
  fl::io::SequenceSource s = fl::io::SequenceSource::fromPath(video);
  s.video_stride = 2;
  const auto seq = fl::io::loadSequence(s);
  ASSERT_EQ(seq.frames.size(), 5u);  // frames 0, 2, 4, 6, 8
  EXPECT_EQ(seq.names[1], "clip.avi#2");
  EXPECT_NEAR(seq.frames[2].at<cv::Vec3b>(20, 20)[0], 100, 6);
  s.max_frames = 3;
  EXPECT_EQ(fl::io::loadSequence(s).frames.size(), 3u);

  writeText(dir / "broken.mp4", "not a video at all");
  const std::string msg = errorOf<InputError>(
      [&] { fl::io::loadSequence(fl::io::SequenceSource::fromPath(dir / "broken.mp4")); });
  EXPECT_NE(msg.find("broken.mp4"), std::string::npos) << msg;
}

TEST(ImageIo, JpegExifOrientationIsApplied) {
  TempDir dir;
  cv::Mat img(20, 40, CV_8UC3, cv::Scalar(200, 200, 200));
  img(cv::Rect(0, 0, 10, 10)).setTo(cv::Scalar(0, 0, 0));  // dark top-left corner
  fl::io::writeImage(dir / "plain.jpg", img);
  std::string bytes = readText(dir / "plain.jpg");
  // APP1 Exif segment with one IFD0 entry: Orientation (0x0112) = 6, "rotate 90° clockwise".
  const unsigned char app1[] = {0xFF, 0xE1, 0x00, 0x22, 'E', 'x', 'i', 'f', 0, 0,
                                'I', 'I', 0x2A, 0x00, 0x08, 0x00, 0x00, 0x00,
                                0x01, 0x00,
                                0x12, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x06, 0x00, 0x00, 0x00,
                                0x00, 0x00, 0x00, 0x00};
  bytes.insert(2, reinterpret_cast<const char*>(app1), sizeof app1);
  writeText(dir / "rotated.jpg", bytes);
  const cv::Mat back = fl::io::loadImage(dir / "rotated.jpg");
  ASSERT_EQ(back.size(), cv::Size(20, 40));
  // After a clockwise quarter turn the dark corner is top-right.
  EXPECT_LT(back.at<cv::Vec3b>(2, 17)[0], 60);
  EXPECT_GT(back.at<cv::Vec3b>(2, 2)[0], 150);
}
