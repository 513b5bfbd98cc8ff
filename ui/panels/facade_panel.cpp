#include "ui/panels/facade_panel.h"

#include <algorithm>
#include <cmath>

#include <QAction>
#include <QCheckBox>
#include <QCoreApplication>
#include <QComboBox>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QLabel>
#include <QListWidget>
#include <QPainter>
#include <QPainterPath>
#include <QPixmap>
#include <QSlider>
#include <QSpinBox>
#include <QToolButton>
#include <QTreeWidget>
#include <QVBoxLayout>

#include <opencv2/core.hpp>

#include "engine/core/error.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "engine/lattice/edits.h"
#include "ui/tools/semantics_tools.h"
#include "ui/panels/panel_widgets.h"

namespace fl::ui {


namespace {

QSpinBox* spin(QWidget* parent, const char* name, int lo, int hi, int step, const QString& tip) {
  auto* s = new QSpinBox(parent);
  s->setObjectName(QString::fromLatin1(name));
  s->setRange(lo, hi);
  s->setSingleStep(step);
  s->setToolTip(tip);
  s->setKeyboardTracking(false);
  return s;
}

QToolButton* button(QWidget* parent, QAction* a) {
  auto* b = new QToolButton(parent);
  b->setDefaultAction(a);
  b->setToolButtonStyle(Qt::ToolButtonTextOnly);
  b->setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Fixed);
  b->setObjectName(a->objectName() + QStringLiteral("Button"));
  return b;
}

void addNode(QTreeWidgetItem* parentItem, QTreeWidget* tree, const grammar::ParseNode& n, const grammar::EditableParse& g) {
  QTreeWidgetItem* item = parentItem ? new QTreeWidgetItem(parentItem) : new QTreeWidgetItem(tree);
  item->setText(0, QString::fromStdString(n.path));
  if (n.leaf || n.children.size() != 2) {
    item->setText(1, g.isNoSplitLeaf(n.path) ? QObject::tr("leaf · no split") : QObject::tr("leaf"));
  } else {
    item->setText(1, QString::fromStdString(grammar::toString(n.op)) + (g.isFixed(n.path) ? QObject::tr(" · locked") : QString()));
    item->setText(2, QString::number(n.ratio, 'f', 3));
    item->setText(3, QString::number(n.thickness, 'f', 3));
    if (const auto* s = g.spread(n.path)) {
      item->setText(4, QStringLiteral("± %1").arg(s->ratio_sd, 0, 'f', 3));
      item->setToolTip(4, QObject::tr("posterior sd of the ratio; support %1 %").arg(qRound(100 * s->support)));
    }
    for (const auto& c : n.children) addNode(item, tree, c, g);
  }
}

}  // namespace

QString scrubSummary(const FacadeSemantics& s) {
  // §6.4 changes the image in two ways: a tile with >= 25 % outliers is replaced whole, and in
  // every other tile the outlier pixels are repainted from the low-rank reconstruction. Both
  // are counted, so "0 replaced" never stands beside an image that visibly changed.
  const int repainted = s.outliers.empty() ? 0 : cv::countNonZero(s.outliers);
  return QCoreApplication::translate("fl::ui::FacadePanel",
                                     "Scrubbed %1×%2: %3 tiles, %4 replaced whole; %5 outlier px repainted "
                                     "(%6 % of the tiled area)")
      .arg(s.clean.cols)
      .arg(s.clean.rows)
      .arg(s.tiles)
      .arg(s.replaced_tiles)
      .arg(repainted)
      .arg(100.0 * s.outlier_fraction, 0, 'f', 1);
}

QString latticeCountText(const lattice::EditableLattice& l, int lattice, const std::vector<int>& windows) {
  if (lattice < 0 || lattice >= static_cast<int>(l.lattices.size()) || lattice >= static_cast<int>(windows.size()))
    return QCoreApplication::translate("fl::ui::FacadePanel", "no lattice");
  // A lattice's nodes are not all windows: a pane reached through another path, or a quad of
  // less than half / more than twice the median size, is no window of its own (latticeWindows).
  // Windows are what the user counts; the nodes stay in brackets where they differ.
  const int n = static_cast<int>(l.lattices[static_cast<std::size_t>(lattice)].nodes.size());
  const int w = windows[static_cast<std::size_t>(lattice)];
  QString text = QCoreApplication::translate("fl::ui::FacadePanel", "#%1: %2 windows").arg(lattice + 1).arg(w);
  if (n != w) text += QCoreApplication::translate("fl::ui::FacadePanel", " (of %1 nodes)").arg(n);
  return text;
}

QString latticeCountText(const lattice::EditableLattice& l) {
  return latticeCountText(l, l.selected, lattice::windowsPerLattice(l));
}

QString latticeSummaryText(const lattice::EditableLattice& l, bool withTokens) {
  const auto tr = [](const char* text) { return QCoreApplication::translate("fl::ui::FacadePanel", text); };
  const int n = static_cast<int>(l.lattices.size());
  QString text = withTokens ? tr("%1 tokens, ").arg(l.base_tokens.size()) : QString();
  text += tr("%1 edges, ").arg(l.edges.size());
  text += (n == 1 ? tr("%1 lattice") : tr("%1 lattices")).arg(n);
  return text + tr("; shown %1").arg(latticeCountText(l));
}

FacadePanel::FacadePanel(FacadeDocument* doc, const FacadePanelActions& actions, QWidget* parent)
    : QWidget(parent), doc_(doc) {
  info_ = infoLabel(this, "facadeInfo");

  auto* lg = new QGroupBox(tr("Window lattice (ch. 5)"), this);
  tokenizer_ = new QComboBox(lg);
  tokenizer_->setObjectName(QStringLiteral("latticeTokenizer"));
  // The engine's names (lattice::toString), as project files and the CLI spell them.
  for (const lattice::TokenizerKind k : {lattice::TokenizerKind::Learned, lattice::TokenizerKind::Rectangles, lattice::TokenizerKind::Dots,
                                     lattice::TokenizerKind::Mser, lattice::TokenizerKind::Ncc})
    tokenizer_->addItem(QString::fromStdString(lattice::toString(k)));
  tokenizer_->setToolTip(tr("learned window evidence (the installed window model; rectangles when none is found), "
                            "§5.3.1 rectangles (windows), §5.4 dots (synthetic NRTs), MSER blobs or NCC peaks of "
                            "a patch (choose it with the NCC Patch tool)"));
  maxRect_ = spin(lg, "latticeMaxRectangles", 10, 5000, 50, tr("§5.3.1: rectangle hypotheses kept (700)"));
  coverage_ = spin(lg, "latticeEdgeCoverage", 0, 100, 1,
                   tr("Beyond §5.3.1: rank rectangles by mean boundary gradient × the share of their sides on an image "
                      "edge (gradient above this many grey levels per px; default 10). Off: the thesis's ranking, "
                      "under which quads spanning two windows win on photos (CMP window F1 0.22 off, 0.35 at 10)"));
  coverage_->setSpecialValueText(tr("off"));
  rectified_ = new QCheckBox(tr("Image is rectified (τθ = 0.1)"), lg);
  rectified_->setObjectName(QStringLiteral("latticeRectified"));
  iterations_ = spin(lg, "latticeIterations", 0, 1000000, 1000, tr("§5.5: MCMC iterations (10,000)"));
  burnIn_ = spin(lg, "latticeBurnIn", 0, 1000000, 100, tr("§5.5: burn-in (1,000)"));
  seed_ = spin(lg, "latticeSeed", 0, 1 << 30, 1, tr("Same seed, same lattice"));
  optionError_ = errorLabel(lg, "facadeOptionError");
  auto* lf = new QFormLayout(lg);
  lf->addRow(tr("Tokenizer"), tokenizer_);
  lf->addRow(tr("Max rectangles"), maxRect_);
  lf->addRow(tr("Edge coverage"), coverage_);
  lf->addRow(rectified_);
  lf->addRow(tr("Iterations"), iterations_);
  lf->addRow(tr("Burn-in"), burnIn_);
  lf->addRow(tr("Seed"), seed_);
  lf->addRow(optionError_);
  auto* lb = new QHBoxLayout();
  lb->addWidget(button(lg, actions.findWindows));
  lb->addWidget(button(lg, actions.resolve));
  lf->addRow(lb);
  auto* tokens = new QCheckBox(tr("Show tokens"), lg);
  tokens->setObjectName(QStringLiteral("showTokens"));
  connect(tokens, &QCheckBox::toggled, actions.showTokens, &QAction::setChecked);
  connect(actions.showTokens, &QAction::toggled, tokens, &QCheckBox::setChecked);
  lf->addRow(tokens);
  lattices_ = new QListWidget(lg);
  lattices_->setObjectName(QStringLiteral("latticeList"));
  lattices_->setMaximumHeight(110);
  lattices_->setToolTip(tr("Discovered lattices, best edge alignment first: choose one to show its windows"));
  lf->addRow(lattices_);
  constraints_ = infoLabel(lg, "constraintsInfo");
  lf->addRow(constraints_);
  trace_ = new QLabel(lg);
  trace_->setObjectName(QStringLiteral("latticeTrace"));
  trace_->setToolTip(tr("Log posterior of the MCMC state over the iterations of the last solve (§5.3.2)"));
  lf->addRow(trace_);

  auto* gg = new QGroupBox(tr("Window interiors (§6.2)"), this);
  partitions_ = spin(gg, "grammarPartitions", 2, 16, 1, tr("p_w: the number of panes per window"));
  parseIterations_ = spin(gg, "grammarIterations", 1, 1000000, 500, tr("MCMC iterations"));
  parseSeed_ = spin(gg, "grammarSeed", 0, 1 << 30, 1, tr("Same seed, same parse"));
  auto* gf = new QFormLayout(gg);
  gf->addRow(tr("Partitions p_w"), partitions_);
  gf->addRow(tr("Iterations"), parseIterations_);
  gf->addRow(tr("Seed"), parseSeed_);
  auto* gb = new QHBoxLayout();
  gb->addWidget(button(gg, actions.parse));
  gb->addWidget(button(gg, actions.reparse));
  gf->addRow(gb);
  tree_ = new QTreeWidget(gg);
  tree_->setObjectName(QStringLiteral("parseTree"));
  tree_->setHeaderLabels({tr("Region"), tr("Rule"), tr("Ratio"), tr("Thick."), tr("Spread")});
  tree_->setRootIsDecorated(true);
  tree_->header()->setStretchLastSection(true);
  tree_->setMinimumHeight(140);
  gf->addRow(tree_);

  // Chapter 6: completion, wall, scrub; and the lattice extras (rectification, bricks).
  auto* sg = new QGroupBox(tr("Semantics (§6.1, §6.3, §6.4)"), this);
  auto* sf = new QFormLayout(sg);
  auto act = [&](const char* n) { return actions.more.value(QString::fromLatin1(n)); };
  auto buttonRow = [&](std::initializer_list<const char*> names) {
    auto* h = new QHBoxLayout();
    for (const char* n : names)
      if (QAction* a = act(n)) h->addWidget(button(sg, a));
    sf->addRow(h);
  };
  auto check = [&](const char* n, const QString& text) {
    auto* c = new QCheckBox(text, sg);
    c->setObjectName(QString::fromLatin1(n) + QStringLiteral("Check"));
    if (QAction* a = act(n)) {
      c->setChecked(a->isChecked());
      connect(c, &QCheckBox::toggled, a, &QAction::setChecked);
      connect(a, &QAction::toggled, c, &QCheckBox::setChecked);
      connect(a, &QAction::changed, c, [c, a]() { c->setEnabled(a->isEnabled()); });
      c->setEnabled(a->isEnabled());
    }
    return c;
  };
  buttonRow({"complete", "acceptAll"});
  inferredInfo_ = infoLabel(sg, "inferredInfo");
  sf->addRow(inferredInfo_);
  buttonRow({"segmentWall"});
  brushRadius_ = spin(sg, "wallBrushRadius", 1, 200, 1, tr("Wall Brush radius, px ([ and ] in the view)"));
  auto* wr = new QHBoxLayout();
  wr->addWidget(check("showWall", tr("Show wall")));
  wr->addWidget(new QLabel(tr("Brush"), sg));
  wr->addWidget(brushRadius_);
  sf->addRow(wr);
  wallInfo_ = infoLabel(sg, "wallInfo");
  sf->addRow(wallInfo_);
  scrubMethod_ = new QComboBox(sg);
  scrubMethod_->setObjectName(QStringLiteral("scrubMethod"));
  scrubMethod_->addItems({QStringLiteral("ppca"), QStringLiteral("pca"), QStringLiteral("rpca"), QStringLiteral("exemplar")});
  scrubMethod_->setToolTip(tr("§6.4: PPCA with EM over the outliers (default), PCA, robust PCA, exemplar inpainting"));
  scrubBases_ = spin(sg, "scrubBases", 1, 64, 1, tr("§6.4: PCA/PPCA bases (8)"));
  auto* sm = new QHBoxLayout();
  sm->addWidget(scrubMethod_, 1);
  sm->addWidget(new QLabel(tr("Bases"), sg));
  sm->addWidget(scrubBases_);
  sf->addRow(tr("Scrub"), sm);
  buttonRow({"scrub", "exportClean"});
  swipe_ = new QSlider(Qt::Horizontal, sg);
  swipe_->setObjectName(QStringLiteral("scrubSwipe"));
  swipe_->setRange(0, 100);
  swipe_->setToolTip(tr("Before | after: the scrubbed texture left of the line, the input right of it"));
  auto* sw = new QHBoxLayout();
  sw->addWidget(check("showClean", tr("Before/after")));
  sw->addWidget(swipe_, 1);
  sf->addRow(sw);
  scrubInfo_ = infoLabel(sg, "scrubInfo");
  sf->addRow(scrubInfo_);
  buttonRow({"rectifyAuto", "clearRectification"});
  auto* br = new QHBoxLayout();
  if (QAction* a = act("findBricks")) br->addWidget(button(sg, a));
  br->addWidget(check("showBricks", tr("Show grid")));
  sf->addRow(br);
  extrasInfo_ = infoLabel(sg, "extrasInfo");
  sf->addRow(extrasInfo_);
  if (actions.brush) {
    brushRadius_->setValue(actions.brush->radius());
    QPointer<WallBrushTool> brush(actions.brush);
    connect(brushRadius_, &QSpinBox::valueChanged, this, [brush](int r) {
      if (brush) brush->setRadius(r);
    });
  }
  connect(scrubMethod_, &QComboBox::currentTextChanged, this, [this](const QString& m) {
    if (loading_ || !doc_ || doc_->isLocked() || m.toStdString() == doc_->semantics().scrub_method) return;
    FacadeSemantics s = doc_->semantics();
    s.scrub_method = m.toStdString();
    doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(s), tr("Scrub method %1").arg(m),
                                                       QStringLiteral("scrub-options")));
  });
  connect(scrubBases_, &QSpinBox::valueChanged, this, [this](int b) {
    if (loading_ || !doc_ || doc_->isLocked() || b == doc_->semantics().scrub_bases) return;
    FacadeSemantics s = doc_->semantics();
    s.scrub_bases = b;
    doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(s), tr("Scrub bases %1").arg(b),
                                                       QStringLiteral("scrub-options")));
  });
  connect(swipe_, &QSlider::valueChanged, this, [this](int v) {
    if (!loading_ && doc_) doc_->setShowClean(!doc_->semantics().clean.empty(), v / 100.0);
  });
  connect(doc, &FacadeDocument::semanticsChanged, this, &FacadePanel::updateSemantics);
  connect(doc, &FacadeDocument::viewStateChanged, this, [this]() {
    loading_ = true;
    swipe_->setValue(qRound(doc_->swipe() * 100));
    loading_ = false;
  });
  connect(doc, &FacadeDocument::liveSolveChanged, this, [this]() {
    if (!doc_) return;
    if (const auto& live = doc_->liveSolve())
      drawTrace(live->trace, tr("live %1/%2 · log p %3").arg(live->iteration).arg(live->iterations).arg(live->log_posterior, 0, 'f', 0));
    else
      updateLattice();
  });

  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(4, 4, 4, 4);
  layout->addWidget(info_);
  layout->addWidget(lg);
  layout->addWidget(gg);
  layout->addWidget(sg);
  layout->addStretch(1);

  connect(tokenizer_, &QComboBox::currentTextChanged, this, &FacadePanel::storeOptions);
  connect(rectified_, &QCheckBox::toggled, this, &FacadePanel::storeOptions);
  for (QSpinBox* s : {maxRect_, coverage_, iterations_, burnIn_, seed_, partitions_, parseIterations_, parseSeed_})
    connect(s, &QSpinBox::valueChanged, this, &FacadePanel::storeOptions);
  connect(lattices_, &QListWidget::currentRowChanged, this, [this](int row) {
    if (loading_ || !doc_ || doc_->isLocked() || row < 0 || row == doc_->lattice().selected) return;
    lattice::EditableLattice l = doc_->lattice();
    l.selected = row;
    l.refresh();
    doc_->undoStack()->push(new ChangeLatticeCommand(doc_, std::move(l), tr("Choose lattice %1").arg(row + 1)));
  });
  connect(doc, &FacadeDocument::optionsChanged, this, &FacadePanel::loadOptions);
  connect(doc, &FacadeDocument::latticeChanged, this, &FacadePanel::updateLattice);
  connect(doc, &FacadeDocument::grammarChanged, this, &FacadePanel::updateGrammar);
  connect(doc, &Document::layersChanged, this, &FacadePanel::updateInfo);
  connect(doc, &Document::contentReset, this, &FacadePanel::updateInfo);
  connect(doc, &Document::lockedChanged, this, [lg, gg, sg](bool locked) {
    lg->setEnabled(!locked);
    gg->setEnabled(!locked);
    sg->setEnabled(!locked);
  });
  loadOptions();
  updateSemantics();
  updateLattice();
  updateGrammar();
}

void FacadePanel::loadOptions() {
  if (!doc_) return;
  loading_ = true;
  const FacadeOptions& o = doc_->options();
  tokenizer_->setCurrentText(QString::fromStdString(lattice::toString(o.lattice.tokenizer)));
  maxRect_->setValue(o.lattice.rectangles.max_rectangles);
  coverage_->setValue(static_cast<int>(std::lround(o.lattice.rectangles.coverage_threshold)));
  rectified_->setChecked(o.lattice.rectangles.tau_theta <= 0.1 + 1e-9);
  iterations_->setValue(o.lattice.mcmc.iterations);
  burnIn_->setValue(o.lattice.mcmc.burn_in);
  seed_->setValue(static_cast<int>(o.lattice.mcmc.seed));
  partitions_->setValue(o.grammar.partitions);
  parseIterations_->setValue(o.grammar.iterations);
  parseSeed_->setValue(static_cast<int>(o.grammar.seed));
  loading_ = false;
}

void FacadePanel::storeOptions() {
  if (loading_ || !doc_ || doc_->isLocked()) return;
  FacadeOptions o = doc_->options();  // copy in
  o.lattice.tokenizer = lattice::tokenizerFromString(tokenizer_->currentText().toStdString());
  o.lattice.rectangles.max_rectangles = maxRect_->value();
  o.lattice.rectangles.coverage_threshold = coverage_->value();
  o.lattice.rectangles.tau_theta = rectified_->isChecked() ? 0.1 : 0.3;  // §5.3.1
  o.lattice.mcmc.iterations = iterations_->value();
  o.lattice.mcmc.burn_in = burnIn_->value();
  o.lattice.mcmc.seed = static_cast<std::uint64_t>(seed_->value());
  o.grammar.partitions = partitions_->value();
  o.grammar.iterations = parseIterations_->value();
  o.grammar.seed = static_cast<std::uint64_t>(parseSeed_->value());
  try {
    o.Check();
    optionError_->hide();
  } catch (const fl::Error& e) {
    optionError_->setText(QString::fromStdString(e.what()));
    optionError_->show();
    return;
  }
  // Copy out: successive edits merge into one undo step.
  doc_->undoStack()->push(new SetFacadeOptionsCommand(doc_, std::move(o), tr("Change facade options"),
                                                      QStringLiteral("options")));
}

void FacadePanel::updateLattice() {
  if (!doc_) return;
  const lattice::EditableLattice& l = doc_->lattice();
  loading_ = true;
  lattices_->clear();
  const std::vector<int> windows = lattice::windowsPerLattice(l);
  for (std::size_t i = 0; i < l.lattices.size(); ++i)
    lattices_->addItem(tr("%1, alignment %2")
                           .arg(latticeCountText(l, static_cast<int>(i), windows))
                           .arg(l.lattices[i].score, 0, 'f', 2));
  if (!l.lattices.empty()) lattices_->setCurrentRow(l.selected);
  loading_ = false;
  const auto& c = l.constraints;
  constraints_->setText(l.empty() ? QString()
                                  : tr("Edits: %1 pinned, %2 forbidden, %3 added, %4 edited, %5 deleted")
                                        .arg(c.pinned.size())
                                        .arg(c.forbidden.size())
                                        .arg(c.added_nodes.size())
                                        .arg(c.edited_quads.size())
                                        .arg(c.deleted_nodes.size()));
  // The log-posterior trace as a small plot.
  drawTrace(l.trace, QString());
  updateInfo();
}

void FacadePanel::drawTrace(const std::vector<double>& trace, const QString& caption) {
  if (trace.size() < 2) {
    trace_->clear();
    trace_->hide();
    return;
  }
  const int w = 240, h = 48;
  QPixmap pm(w, h);
  pm.fill(QColor(0x23, 0x25, 0x28));
  const auto [lo, hi] = std::minmax_element(trace.begin(), trace.end());
  const double span = std::max(1e-9, *hi - *lo);
  QPainterPath path;
  for (std::size_t i = 0; i < trace.size(); ++i) {
    const QPointF p(2 + (w - 4) * double(i) / double(trace.size() - 1), h - 3 - (h - 6) * (trace[i] - *lo) / span);
    if (i == 0)
      path.moveTo(p);
    else
      path.lineTo(p);
  }
  QPainter painter(&pm);
  painter.setRenderHint(QPainter::Antialiasing);
  painter.setPen(QPen(caption.isEmpty() ? QColor(0x3d, 0x8b, 0xff) : QColor(0x40, 0xf0, 0xff), 1.2));
  painter.drawPath(path);
  painter.setPen(QColor(0xb0, 0xb4, 0xba));
  painter.drawText(QRect(4, 2, w - 8, 14), Qt::AlignLeft,
                   caption.isEmpty() ? tr("log p  %1 … %2").arg(*lo, 0, 'f', 0).arg(*hi, 0, 'f', 0) : caption);
  trace_->setPixmap(pm);
  trace_->show();
}

void FacadePanel::updateSemantics() {
  if (!doc_) return;
  const FacadeSemantics& s = doc_->semantics();
  loading_ = true;
  scrubMethod_->setCurrentText(QString::fromStdString(s.scrub_method));
  scrubBases_->setValue(s.scrub_bases);
  loading_ = false;
  int accepted = 0;
  for (const auto& w : s.inferred) accepted += w.accepted ? 1 : 0;
  inferredInfo_->setText(s.completion_mode.empty()
                             ? tr("No completion yet.")
                             : tr("%1 inferred windows (red): %2 accepted, %3 pending. Accept/Reject tool (I): "
                                  "click accepts, right-click rejects.")
                                   .arg(s.inferred.size())
                                   .arg(accepted)
                                   .arg(s.inferred.size() - static_cast<std::size_t>(accepted)));
  if (s.hasWall()) {
    const double share = 100.0 * s.wallPixels() / std::max(1, s.wall_mask.cols * s.wall_mask.rows);
    wallInfo_->setText(tr("Wall %1 % of the image, %2 GMM components, %3 brush strokes; extent %4×%5 at %6,%7")
                           .arg(share, 0, 'f', 1)
                           .arg(s.wall_components)
                           .arg(s.wall_edits)
                           .arg(s.extent.width)
                           .arg(s.extent.height)
                           .arg(s.extent.x)
                           .arg(s.extent.y));
  } else {
    wallInfo_->setText(tr("No wall mask yet."));
  }
  scrubInfo_->setText(s.clean.empty() ? tr("No scrubbed texture yet.")
                                      : scrubSummary(s));
  QString extras;
  if (s.rectification)
    extras = tr("Rectified (%1%2), %3×%4: Find Windows works on the rectified image.")
                 .arg(QString::fromStdString(s.rectification->method))
                 .arg(s.rectification->metric ? tr(", metric") : QString())
                 .arg(s.rectification->size.width)
                 .arg(s.rectification->size.height);
  else
    extras = tr("Not rectified (Rectify tool R: click 4 corners).");
  if (s.bricks)
    extras += tr("<br>Bricks: h %1 px, width %2 px, %3 rows").arg(s.bricks->h, 0, 'f', 2).arg(2 * s.bricks->w, 0, 'f', 2).arg(s.bricks->rows.size());
  extrasInfo_->setText(extras);
}

void FacadePanel::updateGrammar() {
  if (!doc_) return;
  tree_->clear();
  const grammar::EditableParse& g = doc_->grammar();
  if (!g.empty()) addNode(nullptr, tree_, g.tree, g);
  tree_->expandAll();
  for (int c = 0; c < 4; ++c) tree_->resizeColumnToContents(c);
  updateInfo();
}

void FacadePanel::updateInfo() {
  if (!doc_) return;
  const Layer* img = doc_->layer(QStringLiteral("image"));
  QString text;
  if (!img) {
    text = doc_->imagePath().empty() ? tr("No image. Use File ▸ Open Image… or drop a facade photo on the window.")
                                     : tr("Loading %1…").arg(QString::fromStdString(doc_->imagePath().filename().string()));
  } else {
    text = tr("<b>%1</b> %2 × %3 px").arg(img->name.toHtmlEscaped()).arg(img->image.width()).arg(img->image.height());
  }
  const lattice::EditableLattice& l = doc_->lattice();
  if (!l.empty()) {
    text += QStringLiteral("<br>") + latticeSummaryText(l);
    if (l.iterations > 0)
      text += tr("<br>MCMC %1 it., acceptance %2 %, log p %3<br>tokens %4 ms · graph %5 ms · MCMC %6 ms")
                  .arg(l.iterations)
                  .arg(100.0 * l.accepted / std::max(1, l.iterations), 0, 'f', 1)
                  .arg(l.best_log_posterior, 0, 'f', 1)
                  .arg(l.timings_ms.tokens, 0, 'f', 0)
                  .arg(l.timings_ms.graph, 0, 'f', 0)
                  .arg(l.timings_ms.mcmc, 0, 'f', 0);
    if (!l.message.empty()) text += QStringLiteral("<br><i>%1</i>").arg(QString::fromStdString(l.message).toHtmlEscaped());
  }
  const grammar::EditableParse& g = doc_->grammar();
  if (!g.empty())
    text += tr("<br>parse: %1 windows, %2 panes, %3 locks, log L %4")
                .arg(g.quads.size())
                .arg(g.tree.leafCount())
                .arg(g.constraints.fixed.size() + g.constraints.leaves.size())
                .arg(g.log_likelihood, 0, 'f', 1);
  info_->setText(text);
}

}  // namespace fl::ui
