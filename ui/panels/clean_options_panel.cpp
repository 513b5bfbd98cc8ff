#include "ui/panels/clean_options_panel.h"

#include <limits>

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QLabel>
#include <QSpinBox>
#include <QVBoxLayout>

#include "engine/core/error.h"
#include "ui/commands/clean_commands.h"
#include "ui/documents/sequence_document.h"
#include "ui/panels/panel_widgets.h"

namespace fl::ui {

CleanOptionsPanel::CleanOptionsPanel(SequenceDocument* doc, QWidget* parent)
    : QWidget(parent), doc_(doc) {
  appearance_ = new QComboBox(this);
  appearance_->addItems({QStringLiteral("fb-svm"), QStringLiteral("fb-knn"), QStringLiteral("pca-knn"),
                         QStringLiteral("pca-svm"), QStringLiteral("ssd")});
  named(appearance_, "cleanAppearance",
        tr("Appearance likelihood (§4.2.2–4.2.3): filter bank or PCA features with an SVM or "
           "KNN classifier trained on automatically labelled patches, or SSD to the median"));
  patch_ = intSpinBox(this, 5, 61, 2, "cleanPatch", tr("Stage 1 patch side (odd, §4.3)"));
  stage2Patch_ = intSpinBox(this, 3, 101, 2, "cleanStage2Patch", tr("Stage 2 (spatial) patch side (odd)"));
  tauMotion_ = realSpinBox(this, 0.01, 0.99, 0.01, "cleanTauMotion", tr("τ_motion: per-pixel motion gate (§4.2.1)"));
  tMotion_ = realSpinBox(this, 0.05, 1.0, 0.05, "cleanTMotion",
                         tr("T_motion: Stage 1 stops below this likelihood (§4.3)"));
  pca_ = intSpinBox(this, 2, 200, 1, "cleanPca", tr("PCA eigenpatches (§4.2.3)"));
  knnK_ = intSpinBox(this, 1, 100, 1, "cleanKnnK", tr("KNN neighbours k (§4.2.3)"));
  knnThreshold_ = realSpinBox(this, 0.05, 1.0, 0.05, "cleanKnnThreshold", tr("KNN decision threshold (§4.2.3)"));
  svmGamma_ = realSpinBox(this, 0.001, 100.0, 1.0, "cleanSvmGamma", tr("SVM RBF γ (§4.2.3)"));
  svmGamma_->setDecimals(3);
  search_ = new QComboBox(this);
  search_->addItems({QStringLiteral("coarse-to-fine"), QStringLiteral("correlation"),
                     QStringLiteral("exhaustive")});
  named(search_, "cleanStage2Search", tr("Stage 2 exemplar search"));
  blend_ = new QCheckBox(tr("Blend Stage 2 seams"), this);
  named(blend_, "cleanBlend", tr("Gradient-domain blending of Stage 2 seams (§7.3.2)"));
  seed_ = intSpinBox(this, 0, std::numeric_limits<int>::max(), 1, "cleanSeed",
                     tr("Seed of registration and learning: same seed, same result"));
  error_ = fl::ui::errorLabel(this, "cleanOptionsError");  // not the accessor of the same name

  auto* form = new QFormLayout(this);
  form->setContentsMargins(0, 0, 0, 0);
  form->addRow(tr("Appearance"), appearance_);
  form->addRow(tr("Patch (Stage 1)"), patch_);
  form->addRow(tr("Patch (Stage 2)"), stage2Patch_);
  form->addRow(tr("τ_motion"), tauMotion_);
  form->addRow(tr("T_motion"), tMotion_);
  form->addRow(tr("PCA components"), pca_);
  form->addRow(tr("KNN k"), knnK_);
  form->addRow(tr("KNN threshold"), knnThreshold_);
  form->addRow(tr("SVM γ"), svmGamma_);
  form->addRow(tr("Stage 2 search"), search_);
  form->addRow(QString(), blend_);
  form->addRow(tr("Seed"), seed_);
  form->addRow(error_);

  connect(appearance_, &QComboBox::currentTextChanged, this, &CleanOptionsPanel::store);
  connect(search_, &QComboBox::currentTextChanged, this, &CleanOptionsPanel::store);
  for (QSpinBox* s : {patch_, stage2Patch_, pca_, knnK_, seed_})
    connect(s, &QSpinBox::valueChanged, this, &CleanOptionsPanel::store);
  for (QDoubleSpinBox* s : {tauMotion_, tMotion_, knnThreshold_, svmGamma_})
    connect(s, &QDoubleSpinBox::valueChanged, this, &CleanOptionsPanel::store);
  connect(blend_, &QCheckBox::toggled, this, &CleanOptionsPanel::store);
  connect(doc, &SequenceDocument::cleanOptionsChanged, this, &CleanOptionsPanel::load);
  connect(doc, &SequenceDocument::lockedChanged, this, [this](bool locked) { setEnabled(!locked); });
  load();
}

void CleanOptionsPanel::load() {
  if (!doc_) return;
  loading_ = true;
  const auto& o = doc_->cleanOptions();
  const QString a = QString::fromStdString(o.appearance);
  if (appearance_->findText(a) < 0) appearance_->addItem(a);
  appearance_->setCurrentText(a);
  patch_->setValue(o.patch);
  stage2Patch_->setValue(o.stage2_patch);
  tauMotion_->setValue(o.tau_motion);
  tMotion_->setValue(o.T_motion);
  pca_->setValue(o.pca_components);
  knnK_->setValue(o.knn_k);
  knnThreshold_->setValue(o.knn_threshold);
  svmGamma_->setValue(o.svm_gamma);
  const QString s = QString::fromStdString(o.stage2_search);
  if (search_->findText(s) < 0) search_->addItem(s);
  search_->setCurrentText(s);
  blend_->setChecked(o.blend);
  seed_->setValue(static_cast<int>(std::min<std::uint64_t>(o.seed, std::numeric_limits<int>::max())));
  loading_ = false;
  error_->hide();
}

void CleanOptionsPanel::store() {
  if (loading_ || !doc_ || doc_->isLocked()) return;
  fl::pipeline::CleanJobOptions o = doc_->cleanOptions();
  o.appearance = appearance_->currentText().toStdString();
  o.patch = patch_->value();
  o.stage2_patch = stage2Patch_->value();
  o.tau_motion = tauMotion_->value();
  o.T_motion = tMotion_->value();
  o.pca_components = pca_->value();
  o.knn_k = knnK_->value();
  o.knn_threshold = knnThreshold_->value();
  o.svm_gamma = svmGamma_->value();
  o.stage2_search = search_->currentText().toStdString();
  o.blend = blend_->isChecked();
  o.seed = static_cast<std::uint64_t>(seed_->value());
  try {
    fl::pipeline::CleanJobOptions checked = o;
    checked.mosaic = doc_->mosaicOptions();
    checked.Check();
    error_->hide();
  } catch (const fl::Error& e) {
    // Not stored: the document keeps the last valid options, the field shows what is wrong.
    error_->setText(QString::fromStdString(e.what()));
    error_->show();
    return;
  }
  doc_->undoStack()->push(new SetCleanOptionsCommand(doc_, o));
}

}  // namespace fl::ui
