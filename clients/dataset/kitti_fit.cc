#include "clients/dataset/kitti_fit.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "clients/dataset/dataset_io.h"
#include "clients/dataset/wire_json.h"

namespace oltsm::dataset {
namespace {

// Detection families: 0 car, 1 pedestrian, 2 cyclist.
struct GtBox {
  int family = -1;       // −1 = not scored (DontCare, Van, Person_sitting, Tram, ...)
  bool dont_care = false;
  int similar_family = -1;  // Van → car, Person_sitting → pedestrian: matches are ignored, not FP
  int truncated = 0;
  int occluded = 0;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
  double cx = 0, cy = 0, cz = 0;  // lifted centre
};
struct DetBox {
  int family = 0;
  double score = 0.0;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
  double cx = 0, cy = 0, cz = 0;
};

core::Status BadRow(const std::string& path, std::size_t line) {
  return core::InvalidArgument(fmt::format("malformed row {} of {}", line + 1, path), path);
}

core::Result<std::map<int, std::vector<GtBox>>> ReadLabels(const std::string& path) {
  core::Result<std::vector<std::string>> lines = ReadLines(path);
  if (!lines.ok()) return lines.status();
  std::map<int, std::vector<GtBox>> out;
  for (std::size_t i = 0; i < lines->size(); ++i) {
    const std::vector<std::string_view> f = SplitFields((*lines)[i], ' ');
    if (f.empty()) continue;
    if (f.size() < 17) return BadRow(path, i);
    long long frame = 0, trunc = 0, occ = 0;
    double v[11];
    if (!ParseInt(f[0], &frame) || !ParseInt(f[3], &trunc) || !ParseInt(f[4], &occ)) return BadRow(path, i);
    for (int k = 0; k < 11; ++k) {
      if (!ParseDouble(f[static_cast<std::size_t>(6 + k)], &v[k])) return BadRow(path, i);
    }
    GtBox b;
    const std::string_view type = f[2];
    if (type == "Car") b.family = 0;
    if (type == "Pedestrian") b.family = 1;
    if (type == "Cyclist") b.family = 2;
    if (type == "Van") b.similar_family = 0;
    if (type == "Person_sitting") b.similar_family = 1;
    b.dont_care = type == "DontCare";
    b.truncated = static_cast<int>(trunc);
    b.occluded = static_cast<int>(occ);
    b.x1 = v[0], b.y1 = v[1], b.x2 = v[2], b.y2 = v[3];
    const double h = v[4];
    // Location = bottom centre (camera y points down): centre = y − h/2.
    b.cx = v[7], b.cy = v[8] - 0.5 * h, b.cz = v[9];
    out[static_cast<int>(frame)].push_back(b);
  }
  return out;
}

core::Status ReadDetections(const std::string& path, const KittiFitOptions& options,
                            std::map<int, std::vector<DetBox>>* out) {
  core::Result<std::vector<std::string>> lines = ReadLines(path);
  if (!lines.ok()) return lines.status();
  for (std::size_t i = 0; i < lines->size(); ++i) {
    const std::vector<std::string_view> f = SplitFields((*lines)[i], ',');
    if (f.size() == 1 && f[0].empty()) continue;
    if (f.size() < 15) return BadRow(path, i);
    long long frame = 0, type = 0;
    double v[13];
    if (!ParseInt(f[0], &frame) || !ParseInt(f[1], &type)) return BadRow(path, i);
    for (int k = 0; k < 13; ++k) {
      if (!ParseDouble(f[static_cast<std::size_t>(2 + k)], &v[k])) return BadRow(path, i);
    }
    if (v[4] < options.score_threshold) continue;
    DetBox d;
    // PointRCNN types: 1 Pedestrian, 2 Car, 3 Cyclist.
    d.family = type == 2 ? 0 : (type == 1 ? 1 : 2);
    d.x1 = v[0], d.y1 = v[1], d.x2 = v[2], d.y2 = v[3];
    d.score = v[4];
    d.cx = v[8], d.cy = v[9] - 0.5 * v[5], d.cz = v[10];
    (*out)[static_cast<int>(frame)].push_back(d);
  }
  return core::Status::Ok();
}

double Dist(const GtBox& g, const DetBox& d) {
  return std::sqrt((g.cx - d.cx) * (g.cx - d.cx) + (g.cy - d.cy) * (g.cy - d.cy) + (g.cz - d.cz) * (g.cz - d.cz));
}

constexpr double kBinEdges[] = {0, 10, 20, 30, 40, 50, 60, 70, 1000};
constexpr int kBins = 8;

struct Accum {
  int gt = 0;
  int matched = 0;
  double lat_sq = 0.0;
  double lon_sq = 0.0;
};

}  // namespace

core::Result<KittiFit> FitKittiTracking(const std::string& root, const KittiFitOptions& options) {
  KittiFit fit;
  fit.options = options;
  core::Result<std::vector<std::string>> seqmap = ReadLines(root + "/evaluate_tracking.seqmap.val");
  if (!seqmap.ok()) return seqmap.status();
  std::vector<Accum> bins(kBins);
  std::array<Accum, 3> occ{}, trunc{};
  for (const std::string& row : *seqmap) {
    const std::vector<std::string_view> f = SplitFields(row, ' ');
    if (f.size() < 4) continue;
    const std::string seq(f[0]);
    long long last = 0;
    if (!ParseInt(f[3], &last)) return core::InvalidArgument("bad seqmap row: " + row);
    fit.sequences.push_back(seq);
    fit.frames += static_cast<int>(last);
    core::Result<std::map<int, std::vector<GtBox>>> labels = ReadLabels(root + "/label_02/" + seq + ".txt");
    if (!labels.ok()) return labels.status();
    std::map<int, std::vector<DetBox>> dets;
    for (const char* cls : {"Car", "Pedestrian", "Cyclist"}) {
      OLTSM_RETURN_IF_ERROR(ReadDetections(root + "/pointrcnn_val/" + cls + "/" + seq + ".txt", options, &dets));
    }
    for (int frame = 0; frame < static_cast<int>(last); ++frame) {
      static const std::vector<GtBox> kNoGt;
      static const std::vector<DetBox> kNoDet;
      const auto git = labels->find(frame);
      const auto dit = dets.find(frame);
      const std::vector<GtBox>& gts = git == labels->end() ? kNoGt : git->second;
      const std::vector<DetBox>& ds = dit == dets.end() ? kNoDet : dit->second;
      fit.detections += static_cast<int>(ds.size());
      // Greedy matching by centre distance within the family's gate, over
      // all (gt, det) pairs sorted by distance: deterministic and 1:1.
      struct Pair {
        double d;
        std::size_t g, k;
      };
      std::vector<Pair> pairs;
      for (std::size_t g = 0; g < gts.size(); ++g) {
        const int fam = gts[g].family >= 0 ? gts[g].family : gts[g].similar_family;
        if (fam < 0) continue;
        for (std::size_t k = 0; k < ds.size(); ++k) {
          if (ds[k].family != fam) continue;
          const double dist = Dist(gts[g], ds[k]);
          if (dist <= (fam == 0 ? options.gate_car_m : options.gate_small_m)) pairs.push_back({dist, g, k});
        }
      }
      std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
        if (a.d != b.d) return a.d < b.d;
        return a.g != b.g ? a.g < b.g : a.k < b.k;
      });
      std::vector<int> gt_match(gts.size(), -1), det_match(ds.size(), -1);
      for (const Pair& p : pairs) {
        if (gt_match[p.g] >= 0 || det_match[p.k] >= 0) continue;
        gt_match[p.g] = static_cast<int>(p.k);
        det_match[p.k] = static_cast<int>(p.g);
      }
      for (std::size_t g = 0; g < gts.size(); ++g) {
        const GtBox& gt = gts[g];
        if (gt.family < 0) continue;
        const double range = std::sqrt(gt.cx * gt.cx + gt.cy * gt.cy + gt.cz * gt.cz);
        int b = 0;
        while (b + 1 < kBins && range >= kBinEdges[b + 1]) ++b;
        const bool hit = gt_match[g] >= 0;
        bins[static_cast<std::size_t>(b)].gt++;
        if (gt.occluded >= 0 && gt.occluded <= 2) {
          occ[static_cast<std::size_t>(gt.occluded)].gt++;
          if (hit) occ[static_cast<std::size_t>(gt.occluded)].matched++;
        }
        if (gt.truncated >= 0 && gt.truncated <= 2) {
          trunc[static_cast<std::size_t>(gt.truncated)].gt++;
          if (hit) trunc[static_cast<std::size_t>(gt.truncated)].matched++;
        }
        if (!hit) continue;
        bins[static_cast<std::size_t>(b)].matched++;
        fit.true_positives++;
        const DetBox& d = ds[static_cast<std::size_t>(gt_match[g])];
        // Horizontal error split along / across the viewing ray (x, z plane).
        const double hr = std::hypot(gt.cx, gt.cz);
        const double ex = d.cx - gt.cx, ez = d.cz - gt.cz;
        const double along = (ex * gt.cx + ez * gt.cz) / hr;
        const double across = (ex * gt.cz - ez * gt.cx) / hr;
        bins[static_cast<std::size_t>(b)].lat_sq += across * across;
        bins[static_cast<std::size_t>(b)].lon_sq += along * along;
      }
      for (std::size_t k = 0; k < ds.size(); ++k) {
        if (det_match[k] >= 0) continue;  // a true positive, or a Van/Person_sitting (ignored)
        // On a DontCare region (2-D box centre inside it): ignored.
        const double u = 0.5 * (ds[k].x1 + ds[k].x2), v = 0.5 * (ds[k].y1 + ds[k].y2);
        bool ignored = false;
        for (const GtBox& gt : gts) {
          if (gt.dont_care && u >= gt.x1 && u <= gt.x2 && v >= gt.y1 && v <= gt.y2) ignored = true;
        }
        if (!ignored) fit.false_positives++;
      }
    }
  }
  if (fit.frames == 0) return core::NotFound("no sequences in " + root);
  fit.fp_per_frame = static_cast<double>(fit.false_positives) / fit.frames;
  fit.fp_per_tp = fit.true_positives > 0 ? static_cast<double>(fit.false_positives) / fit.true_positives : 0.0;
  for (int b = 0; b < kBins; ++b) {
    const Accum& a = bins[static_cast<std::size_t>(b)];
    KittiRangeBin out;
    out.lo_m = kBinEdges[b];
    out.hi_m = kBinEdges[b + 1];
    out.ground_truth = a.gt;
    out.matched = a.matched;
    out.recall = a.gt > 0 ? static_cast<double>(a.matched) / a.gt : 0.0;
    out.lateral_rms_m = a.matched > 0 ? std::sqrt(a.lat_sq / a.matched) : 0.0;
    out.longitudinal_rms_m = a.matched > 0 ? std::sqrt(a.lon_sq / a.matched) : 0.0;
    fit.bins.push_back(out);
  }
  for (int k = 0; k < 3; ++k) {
    const auto i = static_cast<std::size_t>(k);
    fit.occlusion_gt[i] = occ[i].gt;
    fit.occlusion_recall[i] = occ[i].gt > 0 ? static_cast<double>(occ[i].matched) / occ[i].gt : 0.0;
    fit.truncation_gt[i] = trunc[i].gt;
    fit.truncation_recall[i] = trunc[i].gt > 0 ? static_cast<double>(trunc[i].matched) / trunc[i].gt : 0.0;
  }
  // Logistic recall curve: grid search minimising Σ n_b (recall_b − f(mid_b))².
  double best = 1e300;
  for (int ia = 0; ia <= 100; ++ia) {
    const double rmax = 0.5 + 0.005 * ia;
    for (int ib = 0; ib <= 220; ++ib) {
      const double r50 = 10.0 + 0.5 * ib;
      for (int ic = 0; ic <= 156; ++ic) {
        const double w = 1.0 + 0.25 * ic;
        double cost = 0.0;
        for (const KittiRangeBin& bin : fit.bins) {
          if (bin.ground_truth == 0) continue;
          const double mid = bin.hi_m > 100 ? bin.lo_m + 5.0 : 0.5 * (bin.lo_m + bin.hi_m);
          const double e = bin.recall - rmax / (1.0 + std::exp((mid - r50) / w));
          cost += bin.ground_truth * e * e;
        }
        if (cost < best) {
          best = cost;
          fit.recall_max = rmax;
          fit.r50_m = r50;
          fit.width_m = w;
        }
      }
    }
  }
  // σ_lat = a + b r: weighted linear least squares (weights = matches).
  double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const KittiRangeBin& bin : fit.bins) {
    if (bin.matched < 20) continue;
    const double mid = bin.hi_m > 100 ? bin.lo_m + 5.0 : 0.5 * (bin.lo_m + bin.hi_m);
    const double w = bin.matched;
    sw += w, sx += w * mid, sy += w * bin.lateral_rms_m, sxx += w * mid * mid, sxy += w * mid * bin.lateral_rms_m;
  }
  const double den = sw * sxx - sx * sx;
  if (sw > 0 && std::abs(den) > 1e-12) {
    fit.lateral_b = (sw * sxy - sx * sy) / den;
    fit.lateral_a_m = (sy - fit.lateral_b * sx) / sw;
  }
  return fit;
}

std::string KittiFitToJson(const KittiFit& fit) {
  std::string out = "{\n";
  out += fmt::format("  \"source\": \"KITTI tracking label_02 vs PointRCNN val detections\",\n");
  std::string seqs;
  for (const std::string& s : fit.sequences) {
    if (!seqs.empty()) seqs.push_back(',');
    seqs.append(JsonString(s));
  }
  out += fmt::format("  \"sequences\": [{}],\n", seqs);
  out += fmt::format("  \"score_threshold_logit\": {},\n  \"gate_car_m\": {},\n  \"gate_small_m\": {},\n",
                     Fixed(fit.options.score_threshold, 4), Fixed(fit.options.gate_car_m, 4),
                     Fixed(fit.options.gate_small_m, 4));
  out += fmt::format(
      "  \"frames\": {},\n  \"detections\": {},\n  \"true_positives\": {},\n  \"false_positives\": {},\n"
      "  \"fp_per_frame\": {},\n  \"fp_per_tp\": {},\n",
      fit.frames, fit.detections, fit.true_positives, fit.false_positives, Fixed(fit.fp_per_frame, 4),
      Fixed(fit.fp_per_tp, 4));
  out += "  \"range_bins\": [\n";
  for (std::size_t i = 0; i < fit.bins.size(); ++i) {
    const KittiRangeBin& b = fit.bins[i];
    out += fmt::format(
        "    {{\"lo_m\": {}, \"hi_m\": {}, \"ground_truth\": {}, \"matched\": {}, \"recall\": {}, "
        "\"lateral_rms_m\": {}, \"longitudinal_rms_m\": {}}}{}\n",
        Fixed(b.lo_m, 1), Fixed(b.hi_m, 1), b.ground_truth, b.matched, Fixed(b.recall, 4), Fixed(b.lateral_rms_m, 4),
        Fixed(b.longitudinal_rms_m, 4), i + 1 < fit.bins.size() ? "," : "");
  }
  out += "  ],\n";
  out += fmt::format("  \"recall_logistic\": {{\"recall_max\": {}, \"r50_m\": {}, \"width_m\": {}}},\n",
                     Fixed(fit.recall_max, 4), Fixed(fit.r50_m, 4), Fixed(fit.width_m, 4));
  out += fmt::format("  \"occlusion\": {{\"gt\": [{}, {}, {}], \"recall\": [{}, {}, {}]}},\n", fit.occlusion_gt[0],
                     fit.occlusion_gt[1], fit.occlusion_gt[2], Fixed(fit.occlusion_recall[0], 4),
                     Fixed(fit.occlusion_recall[1], 4), Fixed(fit.occlusion_recall[2], 4));
  out += fmt::format("  \"truncation\": {{\"gt\": [{}, {}, {}], \"recall\": [{}, {}, {}]}},\n", fit.truncation_gt[0],
                     fit.truncation_gt[1], fit.truncation_gt[2], Fixed(fit.truncation_recall[0], 4),
                     Fixed(fit.truncation_recall[1], 4), Fixed(fit.truncation_recall[2], 4));
  out += fmt::format("  \"lateral_sigma\": {{\"a_m\": {}, \"b\": {}}}\n}}\n", Fixed(fit.lateral_a_m, 4),
                     Fixed(fit.lateral_b, 5));
  return out;
}

std::string KittiFitToMarkdown(const KittiFit& fit) {
  std::string out = fmt::format(
      "Sequences {} frames, {} detections ≥ logit {}, {} TP, {} FP → {} FP/frame, {} FP per TP.\n\n",
      fit.frames, fit.detections, Fixed(fit.options.score_threshold, 1), fit.true_positives, fit.false_positives,
      Fixed(fit.fp_per_frame, 3), Fixed(fit.fp_per_tp, 3));
  out += "| range (m) | GT | matched | recall | lateral RMS (m) | longitudinal RMS (m) |\n|---|---|---|---|---|---|\n";
  for (const KittiRangeBin& b : fit.bins) {
    out += fmt::format("| {}–{} | {} | {} | {} | {} | {} |\n", Fixed(b.lo_m, 0),
                       b.hi_m > 100 ? std::string("∞") : Fixed(b.hi_m, 0), b.ground_truth, b.matched,
                       Fixed(b.recall, 3), Fixed(b.lateral_rms_m, 3), Fixed(b.longitudinal_rms_m, 3));
  }
  out += fmt::format("\nLogistic fit: recall(r) = {} / (1 + exp((r − {}) / {})).\n", Fixed(fit.recall_max, 3),
                     Fixed(fit.r50_m, 1), Fixed(fit.width_m, 2));
  out += fmt::format("Occlusion 0/1/2: recall {} / {} / {} (GT {} / {} / {}).\n", Fixed(fit.occlusion_recall[0], 3),
                     Fixed(fit.occlusion_recall[1], 3), Fixed(fit.occlusion_recall[2], 3), fit.occlusion_gt[0],
                     fit.occlusion_gt[1], fit.occlusion_gt[2]);
  out += fmt::format("Truncation 0/1/2: recall {} / {} / {} (GT {} / {} / {}).\n",
                     Fixed(fit.truncation_recall[0], 3), Fixed(fit.truncation_recall[1], 3),
                     Fixed(fit.truncation_recall[2], 3), fit.truncation_gt[0], fit.truncation_gt[1],
                     fit.truncation_gt[2]);
  out += fmt::format("Lateral σ(r) = {} m + {} · r.\n", Fixed(fit.lateral_a_m, 4), Fixed(fit.lateral_b, 5));
  return out;
}

std::string KittiFitToSvg(const KittiFit& fit) {
  // 480×300 plot: x = range 0–80 m, left axis recall 0–1 (bars + fit curve),
  // right axis lateral RMS 0–1 m (dots).
  const double x0 = 50, y0 = 260, w = 400, h = 220;
  auto X = [&](double r) { return x0 + w * std::min(r, 80.0) / 80.0; };
  auto Y = [&](double v) { return y0 - h * std::clamp(v, 0.0, 1.0); };
  std::string out =
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"480\" height=\"300\" font-family=\"sans-serif\" "
      "font-size=\"11\">\n<rect width=\"480\" height=\"300\" fill=\"white\"/>\n";
  out += fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"black\"/>\n", Fixed(x0, 1),
                     Fixed(y0, 1), Fixed(x0 + w, 1));
  out += fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"black\"/>\n", Fixed(x0, 1),
                     Fixed(y0, 1), Fixed(y0 - h, 1));
  for (int r = 0; r <= 80; r += 10) {
    out += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n", Fixed(X(r), 1),
                       Fixed(y0 + 14, 1), r);
  }
  for (int k = 0; k <= 4; ++k) {
    out += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>\n", Fixed(x0 - 4, 1),
                       Fixed(Y(0.25 * k) + 4, 1), Fixed(0.25 * k, 2));
  }
  out += fmt::format("<text x=\"{}\" y=\"290\" text-anchor=\"middle\">range (m)</text>\n", Fixed(x0 + w / 2, 1));
  out += "<text x=\"60\" y=\"30\">bars: recall per bin; line: logistic fit; dots: lateral RMS (m)</text>\n";
  for (const KittiRangeBin& b : fit.bins) {
    const double hi = std::min(b.hi_m, 80.0);
    out += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#9ecae1\" stroke=\"#3182bd\"/>\n",
                       Fixed(X(b.lo_m) + 2, 1), Fixed(Y(b.recall), 1), Fixed(X(hi) - X(b.lo_m) - 4, 1),
                       Fixed(y0 - Y(b.recall), 1));
    if (b.matched > 0) {
      out += fmt::format("<circle cx=\"{}\" cy=\"{}\" r=\"3\" fill=\"#e6550d\"/>\n", Fixed(X(0.5 * (b.lo_m + hi)), 1),
                         Fixed(Y(b.lateral_rms_m), 1));
    }
  }
  std::string path;
  for (int i = 0; i <= 80; ++i) {
    const double r = i;
    const double v = fit.recall_max / (1.0 + std::exp((r - fit.r50_m) / fit.width_m));
    path += fmt::format("{}{},{} ", i == 0 ? "M" : "L", Fixed(X(r), 1), Fixed(Y(v), 1));
  }
  out += fmt::format("<path d=\"{}\" fill=\"none\" stroke=\"#08519c\" stroke-width=\"2\"/>\n</svg>\n", path);
  return out;
}

}  // namespace oltsm::dataset
