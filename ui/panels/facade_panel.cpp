#include "ui/panels/facade_panel.h"

#include <algorithm>

#include <QAction>
#include <QCheckBox>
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
#include <QSpinBox>
#include <QToolButton>
#include <QTreeWidget>
#include <QVBoxLayout>

#include "engine/core/error.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"

namespace fl::ui {

namespace lat = fl::lattice;
namespace gr = fl::grammar;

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

void addNode(QTreeWidgetItem* parentItem, QTreeWidget* tree, const gr::ParseNode& n, const FacadeGrammar& g) {
  QTreeWidgetItem* item = parentItem ? new QTreeWidgetItem(parentItem) : new QTreeWidgetItem(tree);
  item->setText(0, QString::fromStdString(n.path));
  if (n.leaf || n.children.size() != 2) {
    item->setText(1, g.isNoSplitLeaf(n.path) ? QObject::tr("leaf · no split") : QObject::tr("leaf"));
  } else {
    item->setText(1, QString::fromStdString(gr::toString(n.op)) + (g.isFixed(n.path) ? QObject::tr(" · locked") : QString()));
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

FacadePanel::FacadePanel(FacadeDocument* doc, const FacadePanelActions& actions, QWidget* parent)
    : QWidget(parent), doc_(doc) {
  info_ = new QLabel(this);
  info_->setObjectName(QStringLiteral("facadeInfo"));
  info_->setWordWrap(true);

  auto* lg = new QGroupBox(tr("Window lattice (ch. 5)"), this);
  tokenizer_ = new QComboBox(lg);
  tokenizer_->setObjectName(QStringLiteral("latticeTokenizer"));
  tokenizer_->addItems({QStringLiteral("rectangles"), QStringLiteral("dots"), QStringLiteral("mser")});
  tokenizer_->setToolTip(tr("§5.3.1 rectangles (windows), §5.4 dots (synthetic NRTs) or MSER blobs"));
  maxRect_ = spin(lg, "latticeMaxRectangles", 10, 5000, 50, tr("§5.3.1: rectangle hypotheses kept (700)"));
  rectified_ = new QCheckBox(tr("Image is rectified (τθ = 0.1)"), lg);
  rectified_->setObjectName(QStringLiteral("latticeRectified"));
  iterations_ = spin(lg, "latticeIterations", 0, 1000000, 1000, tr("§5.5: MCMC iterations (10,000)"));
  burnIn_ = spin(lg, "latticeBurnIn", 0, 1000000, 100, tr("§5.5: burn-in (1,000)"));
  seed_ = spin(lg, "latticeSeed", 0, 1 << 30, 1, tr("Same seed, same lattice"));
  optionError_ = new QLabel(lg);
  optionError_->setObjectName(QStringLiteral("facadeOptionError"));
  optionError_->setStyleSheet(QStringLiteral("color: #e05050"));
  optionError_->setWordWrap(true);
  optionError_->hide();
  auto* lf = new QFormLayout(lg);
  lf->addRow(tr("Tokenizer"), tokenizer_);
  lf->addRow(tr("Max rectangles"), maxRect_);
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
  constraints_ = new QLabel(lg);
  constraints_->setObjectName(QStringLiteral("constraintsInfo"));
  constraints_->setWordWrap(true);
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

  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(4, 4, 4, 4);
  layout->addWidget(info_);
  layout->addWidget(lg);
  layout->addWidget(gg);
  layout->addStretch(1);

  connect(tokenizer_, &QComboBox::currentTextChanged, this, &FacadePanel::storeOptions);
  connect(rectified_, &QCheckBox::toggled, this, &FacadePanel::storeOptions);
  for (QSpinBox* s : {maxRect_, iterations_, burnIn_, seed_, partitions_, parseIterations_, parseSeed_})
    connect(s, &QSpinBox::valueChanged, this, &FacadePanel::storeOptions);
  connect(lattices_, &QListWidget::currentRowChanged, this, [this](int row) {
    if (loading_ || !doc_ || doc_->isLocked() || row < 0 || row == doc_->lattice().selected) return;
    FacadeLattice l = doc_->lattice();
    l.selected = row;
    l.refresh();
    doc_->undoStack()->push(new ChangeLatticeCommand(doc_, std::move(l), tr("Choose lattice %1").arg(row + 1)));
  });
  connect(doc, &FacadeDocument::optionsChanged, this, &FacadePanel::loadOptions);
  connect(doc, &FacadeDocument::latticeChanged, this, &FacadePanel::updateLattice);
  connect(doc, &FacadeDocument::grammarChanged, this, &FacadePanel::updateGrammar);
  connect(doc, &Document::layersChanged, this, &FacadePanel::updateInfo);
  connect(doc, &Document::contentReset, this, &FacadePanel::updateInfo);
  connect(doc, &Document::lockedChanged, this, [lg, gg](bool locked) {
    lg->setEnabled(!locked);
    gg->setEnabled(!locked);
  });
  loadOptions();
  updateLattice();
  updateGrammar();
}

void FacadePanel::loadOptions() {
  if (!doc_) return;
  loading_ = true;
  const FacadeOptions& o = doc_->options();
  tokenizer_->setCurrentText(QString::fromStdString(lat::toString(o.lattice.tokenizer)));
  maxRect_->setValue(o.lattice.rectangles.max_rectangles);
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
  o.lattice.tokenizer = lat::tokenizerFromString(tokenizer_->currentText().toStdString());
  o.lattice.rectangles.max_rectangles = maxRect_->value();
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
  const FacadeLattice& l = doc_->lattice();
  loading_ = true;
  lattices_->clear();
  for (std::size_t i = 0; i < l.lattices.size(); ++i)
    lattices_->addItem(tr("#%1 — %2 nodes, alignment %3")
                           .arg(i + 1)
                           .arg(l.lattices[i].nodes.size())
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
  if (l.trace.size() >= 2) {
    const int w = 240, h = 48;
    QPixmap pm(w, h);
    pm.fill(QColor(0x23, 0x25, 0x28));
    const auto [lo, hi] = std::minmax_element(l.trace.begin(), l.trace.end());
    const double span = std::max(1e-9, *hi - *lo);
    QPainterPath path;
    for (std::size_t i = 0; i < l.trace.size(); ++i) {
      const QPointF p(2 + (w - 4) * double(i) / double(l.trace.size() - 1), h - 3 - (h - 6) * (l.trace[i] - *lo) / span);
      if (i == 0)
        path.moveTo(p);
      else
        path.lineTo(p);
    }
    QPainter painter(&pm);
    painter.setRenderHint(QPainter::Antialiasing);
    painter.setPen(QPen(QColor(0x3d, 0x8b, 0xff), 1.2));
    painter.drawPath(path);
    painter.setPen(QColor(0xb0, 0xb4, 0xba));
    painter.drawText(QRect(4, 2, w - 8, 14), Qt::AlignLeft, tr("log p  %1 … %2").arg(*lo, 0, 'f', 0).arg(*hi, 0, 'f', 0));
    trace_->setPixmap(pm);
    trace_->show();
  } else {
    trace_->clear();
    trace_->hide();
  }
  updateInfo();
}

void FacadePanel::updateGrammar() {
  if (!doc_) return;
  tree_->clear();
  const FacadeGrammar& g = doc_->grammar();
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
  const FacadeLattice& l = doc_->lattice();
  if (!l.empty()) {
    text += tr("<br>%1 tokens, %2 edges, %3 lattices, %4 windows")
                .arg(l.base_tokens.size())
                .arg(l.edges.size())
                .arg(l.lattices.size())
                .arg(l.windows.size());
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
  const FacadeGrammar& g = doc_->grammar();
  if (!g.empty())
    text += tr("<br>parse: %1 windows, %2 panes, %3 locks, log L %4")
                .arg(g.quads.size())
                .arg(g.tree.leafCount())
                .arg(g.constraints.fixed.size() + g.constraints.leaves.size())
                .arg(g.log_likelihood, 0, 'f', 1);
  info_->setText(text);
}

}  // namespace fl::ui
