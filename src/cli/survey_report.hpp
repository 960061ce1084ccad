// The as-built survey of a walk as files for the inspection record (localization/survey.hpp
// pools the fixes): survey.csv and survey.json (every part measured or unseen: its offset
// with 1-sigma, the departure test, the flag, and the simulated truth when the scene has
// one), and two views of the CAD lines with each part's lines coloured by the magnitude of
// its estimated shift (survey_top.png, x-y; survey_side.png, y-z).
#pragma once

#include <string>
#include <vector>

#include "verge/common/json.hpp"
#include "verge/localization/model_tolerance.hpp"
#include "verge/localization/survey.hpp"
#include "verge/simulation/as_built.hpp"

namespace verge::cad {
class Model;
}

namespace verge::cli {

// `truth`: one deviation per CAD part (simulation::AsBuiltWorld::deviations), or empty when
// the world is not simulated.
Json SurveyToJson(const localization::SurveySummary& survey,
                  const std::vector<simulation::PartDeviation>& truth);

// Writes the four files into `dir` (created when missing); throws verge::Error naming the
// file that cannot be written.
void WriteSurveyReport(const std::string& dir, const cad::Model& model,
                       const localization::SurveySummary& survey,
                       const localization::ModelTolerance& tolerance,
                       const std::vector<simulation::PartDeviation>& truth);

}  // namespace verge::cli
