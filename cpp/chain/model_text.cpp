// A Pinocchio model from its text serialization (pin.Model.saveToString(): Boost's text archive,
// doubles written to 17 digits, so the model arrives bit for bit). Alone in its translation unit:
// the serialization headers are the heaviest ones this project includes.
#include "chain.hpp"

#include <pinocchio/serialization/model.hpp>

namespace ppm {

pin::Model model_from_text(const std::string& text) {
  pin::Model model;
  model.loadFromString(text);
  return model;
}

}  // namespace ppm
