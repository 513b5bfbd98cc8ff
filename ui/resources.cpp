#include "ui/resources.h"

#include <QtCore/qglobal.h>

#include <QDir>

// Q_INIT_RESOURCE must be used outside any namespace.
static void initFacadelabQrc() { Q_INIT_RESOURCE(facadelab); }

namespace fl::ui {
void initResources() {
  static const bool once = (initFacadelabQrc(), true);
  (void)once;
}
}  // namespace fl::ui
