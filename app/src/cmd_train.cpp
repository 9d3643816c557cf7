// `rhp train il`: imitation learning of the learned heuristic on RRT demonstrations
// (heuristic/learned/imitation.h); `rhp train ppo`: reinforcement learning from an imitation model
// (heuristic/learned/ppo.h). Both with progress and ETA on stderr, a CSV log and PNG curves drawn
// by one panel helper. `rhp train ablation`: two PPO runs (the baseline update on and off) side by
// side over their iterations, as CSV and PNG.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "rhp/app/cli_options.h"
#include "rhp/app/command.h"
#include "rhp/app/evaluation.h"
#include "rhp/app/ppo_exchange.h"
#include "rhp/app/process_group.h"
#include "rhp/heuristic/collect.h"
#include "rhp/heuristic/learned/imitation.h"
#include "rhp/heuristic/learned/learned_heuristic.h"
#include "rhp/heuristic/learned/ppo.h"
#include "rhp/heuristic/training_config.h"

namespace rhp::app {
namespace {

struct TrainIlArgs {
  std::vector<std::string> demos;
  std::string action_space = "continuous";
  std::string out;
  std::string config;
  std::string execution;
  std::string training_config;
  std::string csv;  ///< empty: <out>.csv
  std::string png;  ///< empty: <out>.png
  int epochs = 0;   ///< 0: the training config's
  int batch = 0;
  double lr = 0.0;
  double entropy_penalty = -1.0;
  double failed_value_weight = -1.0;  ///< < 0: the training config's
  double validation_share = -1.0;
  int patience = 0;
  long long seed = -1;
  int threads = 0;
  bool resume = false;
  bool quiet = false;
};

void write_csv(const std::string& path, const std::vector<heuristic::ImitationEpoch>& history) {
  std::ofstream out(path, std::ios::trunc);
  out << "epoch,train_loss,train_nll,train_entropy,train_value,val_loss,val_nll,val_entropy,"
         "val_value,seconds,best\n";
  out << std::setprecision(9);
  for (const heuristic::ImitationEpoch& e : history)
    out << e.epoch << "," << e.train_loss << "," << e.train_nll << "," << e.train_entropy << ","
        << e.train_value << "," << e.val_loss << "," << e.val_nll << "," << e.val_entropy << ","
        << e.val_value << "," << e.seconds << "," << (e.best ? 1 : 0) << "\n";
  if (!out) throw std::runtime_error("cannot write CSV file '" + path + "'");
}

struct Curve {
  std::string name;
  cv::Scalar colour;
  std::vector<double> values;
  std::vector<double> x;  ///< x of each value; empty: 1, 2, ..., n
};

/// One panel of a training-curve figure (`rhp train il` and `rhp train ppo`): curves over their
/// x values (epochs or iterations), both axes from the data's range, the legend above the plot
/// area (never over the curves), and a dashed vertical marker at `marker_x` (none if NaN).
void draw_panel(cv::Mat& img, const cv::Rect& area, const std::string& title,
                const std::vector<Curve>& curves, const std::string& x_name, double marker_x,
                const std::string& marker_name) {
  const cv::Scalar black(0, 0, 0);
  const cv::Scalar grey(215, 215, 215);
  const int left = area.x + 60;
  const int right = area.x + area.width - 15;
  const int top = area.y + 50;
  const int bottom = area.y + area.height - 40;
  auto x_of = [](const Curve& c, std::size_t i) {
    return c.x.empty() ? static_cast<double>(i + 1) : c.x[i];
  };
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  double x_lo = lo;
  double x_hi = -lo;
  for (const Curve& c : curves) {
    for (std::size_t i = 0; i < c.values.size(); ++i) {
      lo = std::min(lo, c.values[i]);
      hi = std::max(hi, c.values[i]);
      x_lo = std::min(x_lo, x_of(c, i));
      x_hi = std::max(x_hi, x_of(c, i));
    }
  }
  if (!(x_hi >= x_lo)) return;  // no data
  if (!(hi > lo)) {
    hi = lo + 1e-3;
    lo -= 1e-3;
  }
  const double pad = 0.05 * (hi - lo);
  lo -= pad;
  hi += pad;
  auto xpix = [&](double x) {
    return x_hi <= x_lo
               ? (left + right) / 2
               : left + static_cast<int>(std::lround((x - x_lo) * (right - left) / (x_hi - x_lo)));
  };
  auto ypix = [&](double v) {
    return bottom - static_cast<int>(std::lround((v - lo) / (hi - lo) * (bottom - top)));
  };
  cv::putText(img, title, {area.x + 10, area.y + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1,
              cv::LINE_AA);
  for (int k = 0; k <= 4; ++k) {
    const double v = lo + (hi - lo) * k / 4.0;
    const int y = ypix(v);
    cv::line(img, {left, y}, {right, y}, grey, 1);
    std::ostringstream t;
    t << std::setprecision(3) << v;
    cv::putText(img, t.str(), {area.x + 4, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.35, black, 1,
                cv::LINE_AA);
  }
  const bool marked = std::isfinite(marker_x) && marker_x >= x_lo && marker_x <= x_hi;
  if (marked) {
    const int x = xpix(marker_x);
    for (int y = top; y < bottom; y += 8) cv::line(img, {x, y}, {x, y + 4}, black, 1);
  }
  cv::rectangle(img, {left, top}, {right, bottom}, black, 1);
  std::ostringstream first;
  first << x_name << " " << x_lo;
  std::ostringstream last;
  last << x_hi;
  cv::putText(img, first.str(), {left - 20, bottom + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.35, black, 1,
              cv::LINE_AA);
  cv::putText(img, last.str(), {right - 12, bottom + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.35, black, 1,
              cv::LINE_AA);
  int legend_x = left;
  for (const Curve& c : curves) {
    cv::line(img, {legend_x, area.y + 36}, {legend_x + 20, area.y + 36}, c.colour, 2, cv::LINE_AA);
    cv::putText(img, c.name, {legend_x + 25, area.y + 40}, cv::FONT_HERSHEY_SIMPLEX, 0.4, c.colour,
                1, cv::LINE_AA);
    legend_x += 30 + 9 * static_cast<int>(c.name.size());
    for (std::size_t i = 0; i < c.values.size(); ++i) {
      const cv::Point p(xpix(x_of(c, i)), ypix(c.values[i]));
      cv::circle(img, p, 2, c.colour, cv::FILLED, cv::LINE_AA);
      if (i > 0)
        cv::line(img, {xpix(x_of(c, i - 1)), ypix(c.values[i - 1])}, p, c.colour, 2, cv::LINE_AA);
    }
  }
  if (marked)  // after the curves' legend, never on it
    cv::putText(img, "- - " + marker_name, {legend_x, area.y + 40}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                black, 1, cv::LINE_AA);
}

void write_png(const std::string& path, const std::vector<heuristic::ImitationEpoch>& history,
               bool has_validation, int best_epoch) {
  const int panel_w = 420;
  const int panel_h = 300;
  cv::Mat img(panel_h, 3 * panel_w, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar train_colour(200, 90, 0);
  const cv::Scalar val_colour(0, 110, 230);
  const double best = best_epoch >= 1 ? best_epoch : std::numeric_limits<double>::quiet_NaN();
  auto curves = [&](auto train_of, auto val_of) {
    std::vector<Curve> out = {{"training", train_colour, {}, {}}};
    if (has_validation) out.push_back({"validation", val_colour, {}, {}});
    for (const heuristic::ImitationEpoch& e : history) {
      out[0].values.push_back(train_of(e));
      if (has_validation) out[1].values.push_back(val_of(e));
    }
    return out;
  };
  draw_panel(
      img, {0, 0, panel_w, panel_h}, "total loss",
      curves([](const auto& e) { return e.train_loss; }, [](const auto& e) { return e.val_loss; }),
      "epoch", best, "best");
  draw_panel(
      img, {panel_w, 0, panel_w, panel_h}, "policy NLL of the demonstrated actions",
      curves([](const auto& e) { return e.train_nll; }, [](const auto& e) { return e.val_nll; }),
      "epoch", best, "best");
  draw_panel(img, {2 * panel_w, 0, panel_w, panel_h}, "value MSE to the discounted returns",
             curves([](const auto& e) { return e.train_value; },
                    [](const auto& e) { return e.val_value; }),
             "epoch", best, "best");
  if (!cv::imwrite(path, img)) throw std::runtime_error("cannot write PNG file '" + path + "'");
}

void setup_train_il(CLI::App& il) {
  auto args = std::make_shared<TrainIlArgs>();
  il.add_option("--demos", args->demos,
                "directories of demonstration files (rhp collect --out), one or more")
      ->required();
  il.add_option("--action-space", args->action_space, "discrete or continuous")
      ->check(CLI::IsMember({"discrete", "continuous"}));
  il.add_option("--out", args->out, "model file to write (the best epoch's weights)")->required();
  il.add_option("--config", args->config, "simulation YAML (default: embedded defaults)");
  il.add_option("--execution", args->execution,
                "perturbed (the default: train on noisy observations) or exact")
      ->check(CLI::IsMember({"exact", "perturbed"}));
  il.add_option("--training-config", args->training_config,
                "training YAML (its imitation: section; default: config/training.yaml's values)");
  il.add_option("--epochs", args->epochs, "at most this many epochs")->check(CLI::Range(1, 100000));
  il.add_option("--batch", args->batch, "examples per optimiser step")->check(CLI::Range(1, 65536));
  il.add_option("--lr", args->lr, "Adam learning rate")->check(CLI::Range(1e-8, 1.0));
  il.add_option("--entropy-penalty", args->entropy_penalty, "eta: loss += eta * mean entropy")
      ->check(CLI::Range(0.0, 10.0));
  il.add_option("--failed-value-weight", args->failed_value_weight,
                "weight of a failed teacher episode's step in the value loss, against a solved "
                "one's (0: failed episodes are left out)")
      ->check(CLI::Range(0.0, 100.0));
  il.add_option("--validation-share", args->validation_share,
                "share of tasks held out for validation")
      ->check(CLI::Range(0.0, 0.9));
  il.add_option("--patience", args->patience, "early stopping: epochs without improvement")
      ->check(CLI::Range(1, 100000));
  il.add_option("--seed", args->seed, "seed of weights, split, shuffles, noise")
      ->check(CLI::Range(0LL, 1LL << 30));
  il.add_option("--threads", args->threads, "libtorch intra-op threads (0: one per core)")
      ->check(CLI::Range(0, 256));
  il.add_option("--csv", args->csv, "per-epoch CSV log (default: <out>.csv)");
  il.add_option("--png", args->png, "loss curves (default: <out>.png)");
  il.add_flag("--resume", args->resume, "continue from the checkpoint <out>.ckpt if present");
  il.add_flag("--quiet", args->quiet, "no progress line");
  il.callback([args]() {
    sim::SimConfig sim;
    if (!args->config.empty()) sim = sim::load_sim_config_file(args->config);
    if (!args->execution.empty()) sim.execution.mode = sim::parse_execution_mode(args->execution);
    const sim::ActionSpaceKind space = sim::parse_action_space_kind(args->action_space);
    heuristic::ImitationConfig config;
    if (!args->training_config.empty())
      config = heuristic::load_training_config_file(args->training_config).imitation;
    if (args->epochs > 0) config.epochs = args->epochs;
    if (args->batch > 0) config.batch = args->batch;
    if (args->lr > 0.0) config.lr = args->lr;
    if (args->entropy_penalty >= 0.0) config.entropy_penalty = args->entropy_penalty;
    if (args->validation_share >= 0.0) config.validation_share = args->validation_share;
    if (args->failed_value_weight >= 0.0) config.failed_value_weight = args->failed_value_weight;
    if (args->patience > 0) config.patience = args->patience;
    if (args->seed >= 0) config.seed = static_cast<std::uint64_t>(args->seed);
    const int cores = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
    heuristic::set_inference_threads(args->threads > 0 ? args->threads : cores);

    std::vector<heuristic::Demonstration> demos;
    std::string demo_dirs;
    int solved = 0;
    for (const std::string& directory : args->demos) {
      std::vector<heuristic::Demonstration> found =
          heuristic::read_demo_directory(directory, heuristic::demo_file_info(sim, space));
      int solved_here = 0;
      int value_only_here = 0;
      for (heuristic::Demonstration& d : found) {
        solved_here += d.solved ? 1 : 0;
        value_only_here += !d.solved && !d.steps.empty() ? 1 : 0;
        demos.push_back(std::move(d));
      }
      solved += solved_here;
      std::fprintf(
          stderr,
          "[train il] %zu demonstration records in '%s', %d solved, %d failed episodes %s\n",
          found.size(), directory.c_str(), solved_here, value_only_here,
          config.failed_value_weight > 0.0 ? "for the value only"
                                           : "left out (failed_value_weight 0)");
      demo_dirs += (demo_dirs.empty() ? "" : " ") + directory;
    }

    const std::string csv = args->csv.empty() ? args->out + ".csv" : args->csv;
    const std::string png = args->png.empty() ? args->out + ".png" : args->png;
    heuristic::ImitationRun run;
    run.model_path = args->out;
    run.resume = args->resume;
    run.training_info["command"] = "rhp train il";
    run.training_info["demos"] = demo_dirs;
    run.training_info["demo_tasks_solved"] = std::to_string(solved);
    run.training_info["execution"] = sim::to_string(sim.execution.mode);
    ProgressReporter progress("train il", config.epochs, !args->quiet);
    run.on_epoch = [&](const std::vector<heuristic::ImitationEpoch>& history, int) {
      const heuristic::ImitationEpoch& e = history.back();
      std::ostringstream detail;
      detail << std::setprecision(4) << "loss " << e.train_loss << " / val " << e.val_loss
             << " (nll " << e.val_nll << ", value " << e.val_value << ")" << (e.best ? " *" : "");
      progress.update(e.epoch, detail.str());
      write_csv(csv, history);
    };
    const heuristic::ImitationResult result =
        heuristic::train_imitation(demos, sim, space, config, run);
    progress.finish("best epoch " + std::to_string(result.best_epoch));
    write_csv(csv, result.history);
    write_png(png, result.history, result.val_steps > 0, result.best_epoch);
    const heuristic::ImitationEpoch* best = nullptr;
    for (const heuristic::ImitationEpoch& e : result.history)
      if (e.epoch == result.best_epoch) best = &e;
    std::printf(
        "train il %s: %d training tasks (%d steps), %d validation tasks (%d steps)%s\n"
        "  epochs            %zu%s, %.1f s (%.2f s per epoch)\n",
        sim::to_string(space), result.train_tasks, result.train_steps, result.val_tasks,
        result.val_steps, result.resumed ? ", resumed from the checkpoint" : "",
        result.history.size(), result.early_stopped ? " (stopped early)" : "", result.wall_s,
        result.history.empty() ? 0.0 : result.wall_s / result.history.size());
    if (best != nullptr) {
      std::printf(
          "  best epoch        %d: training loss %.4f (nll %.4f, value %.5f); validation loss "
          "%.4f (nll %.4f, entropy %.3f, value %.5f)\n",
          best->epoch, best->train_loss, best->train_nll, best->train_value, best->val_loss,
          best->val_nll, best->val_entropy, best->val_value);
    }
    std::printf("  model             %s\n  log               %s, %s\n", args->out.c_str(),
                csv.c_str(), png.c_str());
  });
}

struct TrainPpoArgs {
  std::string init;
  std::string out;
  std::string config;
  std::string execution;
  std::string training_config;
  std::string baseline_update;  ///< empty: the training config's; "on" or "off"
  int iterations = 0;           ///< 0: the training config's
  int episodes = 0;
  int eval_tasks = 0;
  long long seed = -1;
  int threads = 0;
  bool resume = false;
  bool quiet = false;
};

void write_ppo_csv(const std::string& path, const std::vector<heuristic::PpoIteration>& history) {
  std::ofstream out(path, std::ios::trunc);
  out << "iteration,episodes,transitions,rollout_success_rate,rollout_drop_rate,"
         "rollout_mean_return,rollout_mean_actions,baseline_value_before,baseline_value_after,"
         "baseline_kl,surrogate,value_loss,entropy,advantage_mean,advantage_std,kl,clip_fraction,"
         "evaluated,eval_success_rate,eval_mean_actions,eval_action_efficiency,eval_mean_return,"
         "rollout_s,optimise_s,eval_s,seconds\n";
  out << std::setprecision(9);
  for (const heuristic::PpoIteration& i : history)
    out << i.iteration << "," << i.episodes << "," << i.transitions << "," << i.rollout_success_rate
        << "," << i.rollout_drop_rate << "," << i.rollout_mean_return << ","
        << i.rollout_mean_actions << "," << i.baseline_value_before << "," << i.baseline_value_after
        << "," << i.baseline_kl << "," << i.surrogate << "," << i.value_loss << "," << i.entropy
        << "," << i.advantage_mean << "," << i.advantage_std << "," << i.kl << ","
        << i.clip_fraction << "," << (i.evaluated ? 1 : 0) << "," << i.eval_success_rate << ","
        << i.eval_mean_actions << "," << i.eval_action_efficiency << "," << i.eval_mean_return
        << "," << i.rollout_s << "," << i.optimise_s << "," << i.eval_s << "," << i.seconds << "\n";
  if (!out) throw std::runtime_error("cannot write CSV file '" + path + "'");
}

/// Six panels over iterations: losses, KL, entropy, returns, success rate, action efficiency.
/// Iteration 0 (the initial model) holds only its held-out evaluation.
void write_ppo_png(const std::string& path, const std::vector<heuristic::PpoIteration>& history,
                   int best_iteration) {
  const int panel_w = 420;
  const int panel_h = 300;
  cv::Mat img(2 * panel_h, 3 * panel_w, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar blue(200, 90, 0);
  const cv::Scalar orange(0, 110, 230);
  const cv::Scalar green(40, 150, 40);
  const cv::Scalar purple(150, 40, 150);
  using Get = double (*)(const heuristic::PpoIteration&);
  auto trained = [&](const std::string& name, cv::Scalar colour, Get get) {
    Curve c{name, colour, {}, {}};
    for (const heuristic::PpoIteration& i : history) {
      if (i.iteration == 0) continue;
      c.values.push_back(get(i));
      c.x.push_back(i.iteration);
    }
    return c;
  };
  auto evaluated = [&](const std::string& name, cv::Scalar colour, Get get) {
    Curve c{name, colour, {}, {}};
    for (const heuristic::PpoIteration& i : history) {
      if (!i.evaluated) continue;
      c.values.push_back(get(i));
      c.x.push_back(i.iteration);
    }
    return c;
  };
  const double best =
      best_iteration >= 0 ? best_iteration : std::numeric_limits<double>::quiet_NaN();
  auto panel = [&](int column, int row, const std::string& title,
                   const std::vector<Curve>& curves) {
    draw_panel(img, {column * panel_w, row * panel_h, panel_w, panel_h}, title, curves, "iteration",
               best, "best");
  };
  panel(0, 0, "losses (PPO surrogate, value MSE)",
        {trained("surrogate", blue, [](const auto& i) { return i.surrogate; }),
         trained("value", orange, [](const auto& i) { return i.value_loss; }),
         trained("baseline value", green, [](const auto& i) { return i.baseline_value_after; })});
  panel(1, 0, "KL(pi_old || pi)",
        {trained("after PPO", blue, [](const auto& i) { return i.kl; }),
         trained("after baseline update", green, [](const auto& i) { return i.baseline_kl; })});
  panel(2, 0, "policy entropy",
        {trained("entropy", purple, [](const auto& i) { return i.entropy; })});
  panel(0, 1, "return per episode (undiscounted)",
        {trained("roll-outs", blue, [](const auto& i) { return i.rollout_mean_return; }),
         evaluated("held-out", orange, [](const auto& i) { return i.eval_mean_return; })});
  panel(1, 1, "success rate",
        {trained("roll-outs (samples)", blue, [](const auto& i) { return i.rollout_success_rate; }),
         evaluated("held-out", orange, [](const auto& i) { return i.eval_success_rate; })});
  panel(2, 1, "held-out action efficiency",
        {evaluated("efficiency", orange, [](const auto& i) { return i.eval_action_efficiency; })});
  if (!cv::imwrite(path, img)) throw std::runtime_error("cannot write PNG file '" + path + "'");
}

void setup_train_ppo(CLI::App& ppo) {
  auto args = std::make_shared<TrainPpoArgs>();
  ppo.add_option("--init", args->init,
                 "model file to start from (rhp train il --out); not read when resuming");
  ppo.add_option("--out", args->out,
                 "output directory: last.model, best.model, checkpoint, ppo.csv, ppo.png")
      ->required();
  ppo.add_option("--iterations", args->iterations, "iterations in total (default: the config's)")
      ->check(CLI::Range(1, 100000));
  ppo.add_option("--config", args->config, "simulation YAML (default: embedded defaults)");
  ppo.add_option("--execution", args->execution,
                 "perturbed (the default: roll-outs in the perturbed world) or exact")
      ->check(CLI::IsMember({"exact", "perturbed"}));
  ppo.add_option("--training-config", args->training_config,
                 "training YAML (its ppo: section; default: config/training.yaml's values)");
  ppo.add_option("--baseline-update", args->baseline_update,
                 "on or off: the baseline update before each optimisation (off: the ablation)")
      ->check(CLI::IsMember({"on", "off"}));
  ppo.add_option("--episodes", args->episodes, "roll-out episodes per iteration")
      ->check(CLI::Range(1, 100000));
  ppo.add_option("--eval-tasks", args->eval_tasks, "held-out tasks per evaluation")
      ->check(CLI::Range(1, 100000));
  ppo.add_option("--seed", args->seed, "seed of samples, perturbations and shuffles")
      ->check(CLI::Range(0LL, 1LL << 30));
  ppo.add_option("--threads", args->threads, "roll-out and libtorch threads (0: one per core)")
      ->check(CLI::Range(0, 256));
  ppo.add_flag("--resume", args->resume, "continue from the checkpoint in --out if present");
  ppo.add_flag("--quiet", args->quiet, "no progress line");
  ppo.callback([args]() {
    sim::SimConfig sim;
    if (!args->config.empty()) sim = sim::load_sim_config_file(args->config);
    if (!args->execution.empty()) sim.execution.mode = sim::parse_execution_mode(args->execution);
    heuristic::PpoConfig config;
    if (!args->training_config.empty())
      config = heuristic::load_training_config_file(args->training_config).ppo;
    if (args->iterations > 0) config.iterations = args->iterations;
    if (args->episodes > 0) config.episodes_per_iteration = args->episodes;
    if (args->eval_tasks > 0) config.eval_tasks = args->eval_tasks;
    if (args->seed >= 0) config.seed = static_cast<std::uint64_t>(args->seed);
    if (!args->baseline_update.empty()) config.baseline_update = args->baseline_update == "on";
    // Roll-out workers: under mpirun the cores are shared among this machine's ranks; the primary
    // optimises alone (its libtorch threads: --threads or one per core, as one process).
    config.threads = threads_per_process(args->threads > 0 ? args->threads : config.threads);
    if (args->init.empty() && !args->resume)
      throw CLI::ValidationError("--init", "a model to start from is required (or --resume)");

    heuristic::PpoRun run;
    run.init_model = args->init;
    run.out_dir = args->out;
    run.resume = args->resume;
    run.optimiser_threads = args->threads;
    run.training_info["command"] = "rhp train ppo";
    run.training_info["init_model"] = args->init;
    run.training_info["execution"] = sim::to_string(sim.execution.mode);
    // Under mpirun every rank runs its share of each iteration's roll-outs; rank 0 optimises,
    // evaluates, writes the files and reports.
    ProcessGroup& group = process_group();
    if (group.size() > 1) run.partition = ppo_partition(group);
    const std::string csv = (std::filesystem::path(args->out) / "ppo.csv").string();
    const std::string png = (std::filesystem::path(args->out) / "ppo.png").string();
    std::unique_ptr<ProgressReporter> progress;
    int first_iteration = 1;
    run.on_start = [&](int first, int iterations) {
      first_iteration = first;
      progress = std::make_unique<ProgressReporter>(
          "train ppo", std::max(0, iterations - first + 1), !args->quiet);
    };
    run.on_iteration = [&](const std::vector<heuristic::PpoIteration>& history, int) {
      const heuristic::PpoIteration& i = history.back();
      std::ostringstream detail;
      detail << "iteration " << i.iteration << ": " << i.transitions << " transitions, roll-out "
             << std::setprecision(3) << 100.0 * i.rollout_success_rate << "% success";
      if (i.evaluated) detail << ", held-out " << 100.0 * i.eval_success_rate << "%";
      detail << ", KL " << std::setprecision(3) << i.kl << ", " << std::setprecision(3) << i.seconds
             << " s";
      progress->update(i.iteration - first_iteration + 1, detail.str());
      // Both logs after every iteration, so that a long run can be watched and survives a stop.
      write_ppo_csv(csv, history);
      int best = 0;
      double best_rate = -1.0;
      for (const heuristic::PpoIteration& h : history)
        if (h.evaluated && h.eval_success_rate > best_rate) {
          best_rate = h.eval_success_rate;
          best = h.iteration;
        }
      write_ppo_png(png, history, best);
    };
    if (group.primary())
      std::fprintf(stderr, "[train ppo] %s, baseline update %s, %d iterations of %d episodes\n",
                   args->resume ? "resuming" : ("from '" + args->init + "'").c_str(),
                   config.baseline_update ? "on" : "off", config.iterations,
                   config.episodes_per_iteration);
    const heuristic::PpoResult result = heuristic::train_ppo(sim, config, run);
    if (!group.primary()) return;  // under mpirun rank 0 reports for every rank
    if (progress) progress->finish("best iteration " + std::to_string(result.best_iteration));
    write_ppo_csv(csv, result.history);
    write_ppo_png(png, result.history, result.best_iteration);
    double iteration_s = 0.0;
    int trained = 0;
    for (const heuristic::PpoIteration& i : result.history) {
      if (i.iteration == 0) continue;
      iteration_s += i.seconds;
      ++trained;
    }
    std::printf("train ppo: %zu iterations recorded%s, %.1f s this run (%.1f s per iteration)\n",
                result.history.size() - 1, result.resumed ? " (resumed)" : "", result.wall_s,
                trained > 0 ? iteration_s / trained : 0.0);
    for (const heuristic::PpoIteration& i : result.history)
      if (i.evaluated)
        std::printf("  iteration %3d  held-out success %5.1f%%  actions %.1f  efficiency %.3f\n",
                    i.iteration, 100.0 * i.eval_success_rate, i.eval_mean_actions,
                    i.eval_action_efficiency);
    std::printf(
        "  best              iteration %d (%.1f%%): %s\n  last              %s\n"
        "  log               %s, %s\n",
        result.best_iteration, 100.0 * result.best_success_rate, result.files.best_model.c_str(),
        result.files.last_model.c_str(), csv.c_str(), png.c_str());
  });
}

// ---- rhp train ablation -----------------------------------------------------------------------

/// The columns of a ppo.csv that the ablation compares, by iteration.
struct PpoLog {
  std::vector<double> iteration;
  std::vector<double> rollout_success;
  std::vector<double> value_error_before;  ///< the baseline's error on the new batch, before
  std::vector<double> eval_iteration;      ///< iterations with a held-out evaluation
  std::vector<double> eval_success;
};

/// Reads `dir`/ppo.csv (rhp train ppo's log). Throws std::runtime_error naming the file and the
/// line of a missing column or a malformed value.
PpoLog read_ppo_log(const std::string& dir) {
  const std::string path = dir + "/ppo.csv";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read '" + path + "' (a directory of rhp train ppo)");
  std::string line;
  std::getline(in, line);
  auto split = [](const std::string& text) {
    std::vector<std::string> fields;
    std::stringstream stream(text);
    for (std::string f; std::getline(stream, f, ',');) fields.push_back(f);
    return fields;
  };
  const std::vector<std::string> header = split(line);
  auto column = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end())
      throw std::runtime_error(path + " line 1: no column '" + name + "' (not a ppo.csv)");
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::size_t c_iteration = column("iteration");
  const std::size_t c_rollout = column("rollout_success_rate");
  const std::size_t c_before = column("baseline_value_before");
  const std::size_t c_evaluated = column("evaluated");
  const std::size_t c_eval = column("eval_success_rate");
  PpoLog log;
  int number = 1;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty()) continue;
    std::vector<double> values;
    for (const std::string& f : split(line)) {
      std::size_t used = 0;
      double v = 0.0;
      try {
        v = std::stod(f, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != f.size())
        throw std::runtime_error(path + " line " + std::to_string(number) + ": '" + f +
                                 "' is not a number");
      values.push_back(v);
    }
    if (values.size() != header.size())
      throw std::runtime_error(path + " line " + std::to_string(number) + ": " +
                               std::to_string(values.size()) + " fields, the header has " +
                               std::to_string(header.size()));
    if (values[c_iteration] > 0) {  // iteration 0 is the initial model: evaluation only
      log.iteration.push_back(values[c_iteration]);
      log.rollout_success.push_back(values[c_rollout]);
      log.value_error_before.push_back(values[c_before]);
    }
    if (values[c_evaluated] != 0.0) {
      log.eval_iteration.push_back(values[c_iteration]);
      log.eval_success.push_back(values[c_eval]);
    }
  }
  if (log.iteration.empty()) throw std::runtime_error(path + ": no trained iteration");
  return log;
}

/// Mean of the values whose x lies in (from, to].
double mean_between(const std::vector<double>& x, const std::vector<double>& v, double from,
                    double to) {
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (x[i] > from && x[i] <= to) {
      sum += v[i];
      ++n;
    }
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

struct TrainAblationArgs {
  std::string on;
  std::string off;
  std::string out = "ablation";
};

void setup_train_ablation(CLI::App& ablation) {
  auto args = std::make_shared<TrainAblationArgs>();
  ablation.add_option("--on", args->on, "rhp train ppo directory, baseline update on")->required();
  ablation.add_option("--off", args->off, "rhp train ppo directory, baseline update off")
      ->required();
  ablation.add_option("--out", args->out, "writes OUT.csv and OUT.png");
  ablation.callback([args]() {
    const PpoLog on = read_ppo_log(args->on);
    const PpoLog off = read_ppo_log(args->off);
    // CSV: one row per iteration of either run; a run without that iteration leaves it empty.
    std::vector<double> iterations = on.iteration;
    iterations.insert(iterations.end(), off.iteration.begin(), off.iteration.end());
    iterations.insert(iterations.end(), on.eval_iteration.begin(), on.eval_iteration.end());
    iterations.insert(iterations.end(), off.eval_iteration.begin(), off.eval_iteration.end());
    std::sort(iterations.begin(), iterations.end());
    iterations.erase(std::unique(iterations.begin(), iterations.end()), iterations.end());
    auto at = [](const std::vector<double>& x, const std::vector<double>& v, double i) {
      const auto it = std::find(x.begin(), x.end(), i);
      if (it == x.end()) return std::string();
      std::ostringstream t;
      t << std::setprecision(9) << v[static_cast<std::size_t>(it - x.begin())];
      return t.str();
    };
    const std::string csv = args->out + ".csv";
    std::ofstream out(csv);
    out << "iteration,heldout_success_on,heldout_success_off,rollout_success_on,"
           "rollout_success_off,value_error_before_on,value_error_before_off\n";
    for (const double i : iterations)
      out << i << "," << at(on.eval_iteration, on.eval_success, i) << ","
          << at(off.eval_iteration, off.eval_success, i) << ","
          << at(on.iteration, on.rollout_success, i) << ","
          << at(off.iteration, off.rollout_success, i) << ","
          << at(on.iteration, on.value_error_before, i) << ","
          << at(off.iteration, off.value_error_before, i) << "\n";
    if (!out) throw std::runtime_error("cannot write CSV file '" + csv + "'");
    const int panel_w = 460;
    const int panel_h = 320;
    cv::Mat img(panel_h, 3 * panel_w, CV_8UC3, cv::Scalar(255, 255, 255));
    const cv::Scalar blue(200, 90, 0);
    const cv::Scalar orange(0, 110, 230);
    const double none = std::numeric_limits<double>::quiet_NaN();
    draw_panel(img, {0, 0, panel_w, panel_h}, "held-out success rate (policy alone)",
               {{"baseline update on", blue, on.eval_success, on.eval_iteration},
                {"off (ablation)", orange, off.eval_success, off.eval_iteration}},
               "iteration", none, "");
    draw_panel(img, {panel_w, 0, panel_w, panel_h}, "roll-out success rate (training tasks)",
               {{"baseline update on", blue, on.rollout_success, on.iteration},
                {"off (ablation)", orange, off.rollout_success, off.iteration}},
               "iteration", none, "");
    draw_panel(img, {2 * panel_w, 0, panel_w, panel_h},
               "value error on the new batch, before its update",
               {{"baseline update on", blue, on.value_error_before, on.iteration},
                {"off (ablation)", orange, off.value_error_before, off.iteration}},
               "iteration", none, "");
    const std::string png = args->out + ".png";
    if (!cv::imwrite(png, img)) throw std::runtime_error("cannot write PNG file '" + png + "'");
    // The held-out success by quarter of the shorter run: does forgetting show?
    const double last = std::min(on.iteration.back(), off.iteration.back());
    std::printf("ablation over %g iterations (held-out success of the policy alone)\n", last);
    std::printf("  %-22s %10s %10s\n", "iterations", "on", "off");
    auto rate = [](double r) {
      char text[32];
      if (std::isnan(r)) return std::string("—");
      std::snprintf(text, sizeof text, "%.1f%%", 100.0 * r);
      return std::string(text);
    };
    std::printf("  %-22s %10s %10s\n", "0 (initial)",
                rate(mean_between(on.eval_iteration, on.eval_success, -1.0, 0.0)).c_str(),
                rate(mean_between(off.eval_iteration, off.eval_success, -1.0, 0.0)).c_str());
    for (int q = 0; q < 4; ++q) {
      const double from = std::floor(last * q / 4.0);
      const double to = std::floor(last * (q + 1) / 4.0);
      const std::string label =
          std::to_string(static_cast<int>(from) + 1) + "-" + std::to_string(static_cast<int>(to));
      std::printf("  %-22s %10s %10s\n", label.c_str(),
                  rate(mean_between(on.eval_iteration, on.eval_success, from, to)).c_str(),
                  rate(mean_between(off.eval_iteration, off.eval_success, from, to)).c_str());
    }
    std::printf("  files             %s, %s\n", csv.c_str(), png.c_str());
  });
}

void setup_train(CLI::App& sub) {
  sub.require_subcommand(1);
  setup_train_il(*sub.add_subcommand("il", "Imitation learning on RRT demonstrations"));
  setup_train_ppo(*sub.add_subcommand(
      "ppo", "Reinforcement learning (PPO with the baseline update) from an imitation model"));
  setup_train_ablation(*sub.add_subcommand(
      "ablation", "Two PPO runs, the baseline update on and off, side by side (CSV and PNG)"));
}

const bool kRegistered = register_command(
    {"train", "Train the learned heuristic (il: imitation learning, ppo: reinforcement learning)",
     &setup_train});

}  // namespace
}  // namespace rhp::app
