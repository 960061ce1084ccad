#include "verge/common/camera.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <opencv2/core.hpp>
#include <sstream>
#include <vector>

#include "verge/common/error.hpp"

namespace verge {

void CameraIntrinsics::Validate(const std::string& what) const {
  VERGE_THROW_IF(width <= 0 || height <= 0 || width > 20000 || height > 20000,
                 what << ": image size " << width << "x" << height << " is not in 1..20000 pixels");
  VERGE_THROW_IF(!(std::isfinite(fx) && std::isfinite(fy) && fx > 0 && fy > 0),
                 what << ": focal lengths fx=" << fx << ", fy=" << fy << " must be positive");
  VERGE_THROW_IF(!(std::isfinite(cx) && std::isfinite(cy) && cx >= 0 && cy >= 0 && cx <= width &&
                   cy <= height),
                 what << ": principal point (" << cx << ", " << cy << ") is outside the " << width
                      << "x" << height << " image");
  for (double d : distortion) {
    VERGE_THROW_IF(!std::isfinite(d) || std::abs(d) > 100.0,
                   what << ": distortion coefficient " << d << " is not a sane finite number");
  }
}

bool CameraIntrinsics::HasDistortion() const {
  for (double d : distortion) {
    if (d != 0.0) return true;
  }
  return false;
}

Vec2 CameraIntrinsics::Distort(const Vec2& xn) const {
  const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2], p2 = distortion[3],
               k3 = distortion[4];
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

Vec2 CameraIntrinsics::Undistort(const Vec2& xd) const {
  if (!HasDistortion()) return xd;
  Vec2 x = xd;
  for (int i = 0; i < 50; ++i) {
    const Vec2 err = Distort(x) - xd;
    x -= err;
    if (err.squaredNorm() < 1e-24) break;
  }
  return x;
}

std::optional<Vec2> CameraIntrinsics::Project(const Vec3& p_in_cam) const {
  if (p_in_cam.z() <= 1e-9) return std::nullopt;
  return PixelFromNormalized({p_in_cam.x() / p_in_cam.z(), p_in_cam.y() / p_in_cam.z()});
}

Vec2 CameraIntrinsics::PixelFromNormalized(const Vec2& xn) const {
  const Vec2 xd = Distort(xn);
  return {fx * xd.x() + cx, fy * xd.y() + cy};
}

Vec2 CameraIntrinsics::NormalizedFromPixel(const Vec2& pixel) const {
  return Undistort({(pixel.x() - cx) / fx, (pixel.y() - cy) / fy});
}

Vec3 CameraIntrinsics::RayFromPixel(const Vec2& pixel) const {
  const Vec2 xn = NormalizedFromPixel(pixel);
  return Vec3(xn.x(), xn.y(), 1.0).normalized();
}

bool CameraIntrinsics::InImage(const Vec2& pixel, double margin) const {
  return pixel.x() >= -0.5 + margin && pixel.y() >= -0.5 + margin &&
         pixel.x() <= width - 0.5 - margin && pixel.y() <= height - 0.5 - margin;
}

namespace {

// Refuses an opencv-matrix node whose declared size is not what the field allows, before
// OpenCV allocates it (a 300-byte file may declare 2^31 rows).
void CheckMatrixNode(const cv::FileNode& node, const std::string& path, const char* field,
                     int max_elements) {
  if (node.empty() || !node.isMap()) return;  // left to the reader's own checks
  const cv::FileNode rows = node["rows"], cols = node["cols"];
  VERGE_THROW_IF(!rows.isInt() || !cols.isInt(),
                 path << ": '" << field << "' must be an opencv-matrix with integer rows and cols");
  const long long r = static_cast<int>(rows), c = static_cast<int>(cols);
  VERGE_THROW_IF(r <= 0 || c <= 0 || r * c > max_elements,
                 path << ": '" << field << "' declares " << r << "x" << c << " elements; at most "
                      << max_elements << " are allowed");
  const cv::FileNode data = node["data"];
  VERGE_THROW_IF(!data.isSeq() || static_cast<long long>(data.size()) != r * c,
                 path << ": '" << field << "' data has " << (data.isSeq() ? data.size() : 0)
                      << " numbers, its header says " << r * c);
}

}  // namespace

namespace {

// A camera file is one small YAML document as OpenCV writes it: at most one "%YAML"
// directive, first in the file, and at most one "---" document marker. OpenCV 4.6's parser
// loops forever on some files with several directives or markers (fuzz finding 5), so those
// are refused before it sees them, naming the line. Returns the file's text.
std::string CheckCameraYamlText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  VERGE_THROW_IF(!in, path << ": cannot open camera file");
  constexpr std::size_t kMaxBytes = 1 << 20;
  std::string text(kMaxBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  VERGE_THROW_IF(text.size() > kMaxBytes,
                 path << ": camera file larger than 1 MiB (not a camera calibration)");
  int line_no = 0, directives = 0, markers = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(start, end - start);
    ++line_no;
    if (line.find("%YAML") != std::string::npos) {
      VERGE_THROW_IF(
          line_no != 1 || line.rfind("%YAML", 0) != 0 || ++directives > 1,
          path << ":" << line_no << ": a %YAML directive may only open the file (one document)");
    }
    if (line.rfind("---", 0) == 0) {
      const std::string rest = line.substr(3);
      VERGE_THROW_IF(
          rest.find_first_not_of(" \t\r") != std::string::npos || ++markers > 1,
          path << ":" << line_no << ": one '---' document marker alone on its line is allowed");
    }
    start = end + 1;
  }
  return text;
}

}  // namespace

namespace {

// A ROS camera_info matrix field {rows, cols, data}: checks the declared shape against
// (rows, cols) before reading, and every number.
std::vector<double> ReadRosMatrix(const cv::FileStorage& fs, const std::string& path,
                                  const char* field, int rows, int cols, bool required) {
  const cv::FileNode node = fs[field];
  if (node.empty() && !required) return {};
  VERGE_THROW_IF(node.empty() || !node.isMap(),
                 path << ": missing '" << field << "' (a map with rows, cols and data)");
  const cv::FileNode r = node["rows"], c = node["cols"], data = node["data"];
  VERGE_THROW_IF(!r.isInt() || !c.isInt(),
                 path << ": '" << field << "' needs integer 'rows' and 'cols'");
  const int nr = static_cast<int>(r), nc = static_cast<int>(c);
  if (rows > 0) {
    VERGE_THROW_IF(nr != rows || nc != cols, path << ": '" << field << "' is " << nr << "x" << nc
                                                  << ", expected " << rows << "x" << cols);
  } else {
    VERGE_THROW_IF(nr <= 0 || nc <= 0 || static_cast<long long>(nr) * nc > 14,
                   path << ": '" << field << "' declares " << nr << "x" << nc
                        << " elements; at most 14 are allowed");
  }
  VERGE_THROW_IF(
      !data.isSeq() || static_cast<long long>(data.size()) != static_cast<long long>(nr) * nc,
      path << ": '" << field << "/data' has " << (data.isSeq() ? data.size() : 0)
           << " numbers, rows x cols is " << nr * nc);
  std::vector<double> out;
  for (const cv::FileNode& v : data) {
    VERGE_THROW_IF(!v.isReal() && !v.isInt(),
                   path << ": '" << field << "/data' holds a value that is not a number");
    const double x = static_cast<double>(v);
    VERGE_THROW_IF(!std::isfinite(x), path << ": '" << field << "/data' holds a non-finite number");
    out.push_back(x);
  }
  return out;
}

void ReadRosCameraInfo(const cv::FileStorage& fs, const std::string& path, CameraIntrinsics* cam) {
  const std::vector<double> k = ReadRosMatrix(fs, path, "camera_matrix", 3, 3, true);
  cam->fx = k[0];
  cam->cx = k[2];
  cam->fy = k[4];
  cam->cy = k[5];
  VERGE_THROW_IF(std::abs(k[1]) > 1e-9, path << ": 'camera_matrix' has a skew term; verge models "
                                                "zero skew");
  VERGE_THROW_IF(k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0,
                 path << ": 'camera_matrix' last rows must be [0 fy cy] and [0 0 1]");
  std::string model = "plumb_bob";
  const cv::FileNode m = fs["distortion_model"];
  if (!m.empty()) {
    VERGE_THROW_IF(!m.isString(), path << ": 'distortion_model' must be a string");
    model = static_cast<std::string>(m);
  }
  VERGE_THROW_IF(model != "plumb_bob" && model != "rational_polynomial",
                 path << ": 'distortion_model' is '" << model
                      << "'; verge reads plumb_bob (and rational_polynomial with k4..k6 zero)");
  const std::vector<double> d = ReadRosMatrix(fs, path, "distortion_coefficients", 0, 0, false);
  for (size_t i = 0; i < d.size(); ++i) {
    if (i < 5) {
      cam->distortion[i] = d[i];
    } else {
      VERGE_THROW_IF(d[i] != 0.0, path << ": 'distortion_coefficients' term " << i
                                       << " is non-zero; verge supports k1,k2,p1,p2,k3 only");
    }
  }
  ReadRosMatrix(fs, path, "rectification_matrix", 3, 3, false);
  ReadRosMatrix(fs, path, "projection_matrix", 3, 4, false);
  const cv::FileNode name = fs["camera_name"];
  VERGE_THROW_IF(!name.empty() && !name.isString(), path << ": 'camera_name' must be a string");
}

}  // namespace

CameraIntrinsics ReadCameraYaml(const std::string& path, CameraFileLayout* layout) {
  std::string text;
  {
    std::error_code ec;
    VERGE_THROW_IF(!std::filesystem::is_regular_file(path, ec),
                   path << ": no such camera file (or not a regular file)");
    text = CheckCameraYamlText(path);
  }
  // OpenCV tells YAML from XML by the "%YAML" directive; ROS camera_info files have none.
  if (text.rfind("%YAML", 0) != 0) text = "%YAML:1.0\n" + text;
  cv::FileStorage fs;
  try {
    if (!fs.open(text,
                 cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML)) {
      throw Error(path, "not an OpenCV FileStorage YAML camera file");
    }
  } catch (const cv::Exception& e) {
    throw Error(path, std::string("not an OpenCV FileStorage YAML camera file (") + e.msg + ")");
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    // OpenCV 4.6's YAML parser throws std::length_error on an empty key (" : 3").
    throw Error(path, std::string("not an OpenCV FileStorage YAML camera file (") + e.what() + ")");
  }
  CameraIntrinsics cam;
  try {
    const cv::FileNode w = fs["image_width"], h = fs["image_height"];
    VERGE_THROW_IF(w.empty() || !w.isInt(), path << ": missing or non-integer 'image_width'");
    VERGE_THROW_IF(h.empty() || !h.isInt(), path << ": missing or non-integer 'image_height'");
    cam.width = static_cast<int>(w);
    cam.height = static_cast<int>(h);
    // OpenCV writes every matrix with its element type "dt"; camera_calibration_parsers
    // writes plain {rows, cols, data} maps.
    const cv::FileNode km = fs["camera_matrix"];
    const bool ros = km.isMap() && km["dt"].empty();
    if (layout != nullptr)
      *layout = ros ? CameraFileLayout::kRosCameraInfo : CameraFileLayout::kOpenCv;
    if (ros) {
      ReadRosCameraInfo(fs, path, &cam);
      cam.Validate(path);
      return cam;
    }
    cv::Mat K, D;
    CheckMatrixNode(fs["camera_matrix"], path, "camera_matrix", 9);
    CheckMatrixNode(fs["distortion_coefficients"], path, "distortion_coefficients", 14);
    fs["camera_matrix"] >> K;
    VERGE_THROW_IF(K.empty() || K.rows != 3 || K.cols != 3,
                   path << ": 'camera_matrix' must be a 3x3 opencv-matrix");
    K.convertTo(K, CV_64F);
    cam.fx = K.at<double>(0, 0);
    cam.fy = K.at<double>(1, 1);
    cam.cx = K.at<double>(0, 2);
    cam.cy = K.at<double>(1, 2);
    VERGE_THROW_IF(std::abs(K.at<double>(0, 1)) > 1e-9,
                   path << ": 'camera_matrix' has a skew term; verge models zero skew");
    const cv::FileNode dn = fs["distortion_coefficients"];
    if (!dn.empty()) {
      dn >> D;
      VERGE_THROW_IF(D.empty() && !dn.empty(),
                     path << ": 'distortion_coefficients' is not an opencv-matrix");
      D.convertTo(D, CV_64F);
      const int n = static_cast<int>(D.total());
      VERGE_THROW_IF(n != 4 && n != 5 && n != 8 && n != 12 && n != 14,
                     path << ": 'distortion_coefficients' has " << n
                          << " terms; OpenCV uses 4, 5, 8, 12 or 14");
      for (int i = 0; i < n; ++i) {
        const double d = D.at<double>(i);
        if (i < 5) {
          cam.distortion[i] = d;
        } else {
          VERGE_THROW_IF(d != 0.0, path << ": distortion term " << i
                                        << " is non-zero; verge supports k1,k2,p1,p2,k3 only");
        }
      }
    }
  } catch (const cv::Exception& e) {
    throw Error(path, std::string("malformed camera file (") + e.msg + ")");
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path, std::string("malformed camera file (") + e.what() + ")");
  }
  cam.Validate(path);
  return cam;
}

void WriteCameraYaml(const std::string& path, const CameraIntrinsics& camera) {
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    throw Error(path, std::string("cannot write camera file (") + e.msg + ")");
  }
  VERGE_THROW_IF(!fs.isOpened(), path << ": cannot write camera file");
  fs << "image_width" << camera.width << "image_height" << camera.height;
  cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::Mat D(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) D.at<double>(i) = camera.distortion[i];
  fs << "camera_matrix" << K << "distortion_coefficients" << D;
}

namespace {
void WriteRosMatrix(std::ostream& out, const char* field, int rows, int cols, const double* data) {
  out << field << ":\n  rows: " << rows << "\n  cols: " << cols << "\n  data: [";
  for (int i = 0; i < rows * cols; ++i) out << (i ? ", " : "") << data[i];
  out << "]\n";
}
}  // namespace

void WriteRosCameraInfoYaml(const std::string& path, const CameraIntrinsics& camera,
                            const std::string& camera_name,
                            const Eigen::Matrix<double, 3, 4>& projection) {
  camera.Validate(path);
  VERGE_THROW_IF(!AllFinite(projection), path << ": projection matrix is not finite");
  std::ostringstream out;
  out << std::setprecision(17);
  out << "image_width: " << camera.width << "\nimage_height: " << camera.height
      << "\ncamera_name: " << (camera_name.empty() ? "camera" : camera_name) << "\n";
  const double k[9] = {camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1};
  WriteRosMatrix(out, "camera_matrix", 3, 3, k);
  out << "distortion_model: plumb_bob\n";
  WriteRosMatrix(out, "distortion_coefficients", 1, 5, camera.distortion.data());
  const double r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  WriteRosMatrix(out, "rectification_matrix", 3, 3, r);
  double p[12];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) p[i * 4 + j] = projection(i, j);
  }
  WriteRosMatrix(out, "projection_matrix", 3, 4, p);
  std::ofstream file(path, std::ios::binary);
  VERGE_THROW_IF(!file, path << ": cannot write camera file");
  file << out.str();
  VERGE_THROW_IF(!file, path << ": cannot write camera file");
}

void WriteStereoCameraInfoYaml(const std::string& left_path, const std::string& right_path,
                               const CameraIntrinsics& left, const CameraIntrinsics& right,
                               const Pose3& right_T_left, const std::string& camera_name) {
  Mat3 kl, kr;
  kl << left.fx, 0, left.cx, 0, left.fy, left.cy, 0, 0, 1;
  kr << right.fx, 0, right.cx, 0, right.fy, right.cy, 0, 0, 1;
  Eigen::Matrix<double, 3, 4> pl = Eigen::Matrix<double, 3, 4>::Zero(), pr;
  pl.leftCols<3>() = kl;
  pr.leftCols<3>() = kr * right_T_left.linear();
  pr.col(3) = kr * right_T_left.translation();
  WriteRosCameraInfoYaml(left_path, left, camera_name + "/left", pl);
  WriteRosCameraInfoYaml(right_path, right, camera_name + "/right", pr);
}

}  // namespace verge
