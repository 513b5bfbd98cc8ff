#include "ui/panels/mosaic_options_panel.h"

#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QGroupBox>
#include <QLabel>
#include <QSpinBox>
#include <QVBoxLayout>

#include "engine/core/error.h"
#include "engine/mosaic/feature_types.h"
#include "ui/commands/sequence_commands.h"
#include "ui/documents/sequence_document.h"
#include "ui/panels/panel_widgets.h"

namespace fl::ui {

MosaicOptionsPanel::MosaicOptionsPanel(SequenceDocument* doc, QWidget* parent)
    : QWidget(parent), doc_(doc) {
  info_ = infoLabel(this, "sequenceInfo");

  auto* group = new QGroupBox(tr("Mosaic (§4.1)"), this);
  features_ = new QComboBox(group);
  features_->setObjectName(QStringLiteral("mosaicFeatures"));
  for (const std::string& name : fl::mosaic::featureTypeNames()) features_->addItem(QString::fromStdString(name));
  features_->setToolTip(tr("Feature detector used to register consecutive frames"));
  maxFeatures_ = intSpinBox(group, 100, 100000, 500, "mosaicMaxFeatures");
  ransac_ = realSpinBox(group, 0.5, 50.0, 0.5, "mosaicRansac");
  ransac_->setSuffix(tr(" px"));
  reference_ = intSpinBox(group, -1, 100000, 1, "mosaicReference");
  reference_->setSpecialValueText(tr("middle (⌈N/2⌉)"));
  reference_->setToolTip(tr("Index of the frame the mosaic is drawn in, counted from 0 (as in the exported "
                            "JSON); -1 = the middle frame (§4.1.1)"));
  error_ = errorLabel(group, "mosaicOptionsError");

  auto* form = new QFormLayout(group);
  form->addRow(tr("Features"), features_);
  form->addRow(tr("Max features"), maxFeatures_);
  form->addRow(tr("RANSAC threshold"), ransac_);
  form->addRow(tr("Reference frame"), reference_);
  form->addRow(error_);

  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(4, 4, 4, 4);
  layout->addWidget(info_);
  layout->addWidget(group);
  layout->addStretch(1);

  connect(features_, &QComboBox::currentTextChanged, this, &MosaicOptionsPanel::store);
  connect(maxFeatures_, &QSpinBox::valueChanged, this, &MosaicOptionsPanel::store);
  connect(ransac_, &QDoubleSpinBox::valueChanged, this, &MosaicOptionsPanel::store);
  connect(reference_, &QSpinBox::valueChanged, this, &MosaicOptionsPanel::store);
  connect(doc, &SequenceDocument::mosaicOptionsChanged, this, &MosaicOptionsPanel::load);
  connect(doc, &SequenceDocument::framesReset, this, &MosaicOptionsPanel::updateInfo);
  connect(doc, &SequenceDocument::framesLoaded, this, &MosaicOptionsPanel::updateInfo);
  connect(doc, &SequenceDocument::frameIncludedChanged, this, &MosaicOptionsPanel::updateInfo);
  connect(doc, &SequenceDocument::mosaicChanged, this, &MosaicOptionsPanel::updateInfo);
  connect(doc, &SequenceDocument::lockedChanged, this, [this](bool locked) { setEnabled(!locked); });
  load();
  updateInfo();
}

void MosaicOptionsPanel::load() {
  if (!doc_) return;
  loading_ = true;
  const auto& o = doc_->mosaicOptions();
  const QString f = QString::fromStdString(o.features);
  if (features_->findText(f) < 0) features_->addItem(f);
  features_->setCurrentText(f);
  maxFeatures_->setValue(o.max_features);
  ransac_->setValue(o.ransac_reproj_px);
  reference_->setValue(o.reference);
  loading_ = false;
}

void MosaicOptionsPanel::store() {
  if (loading_ || !doc_ || doc_->isLocked()) return;
  fl::pipeline::MosaicJobOptions o = doc_->mosaicOptions();
  o.features = features_->currentText().toStdString();
  o.max_features = maxFeatures_->value();
  o.ransac_reproj_px = ransac_->value();
  o.reference = reference_->value();
  try {
    o.Check();
    error_->hide();
  } catch (const fl::Error& e) {
    error_->setText(QString::fromStdString(e.what()));
    error_->show();
    return;
  }
  doc_->undoStack()->push(new SetMosaicOptionsCommand(doc_, o));
}

void MosaicOptionsPanel::updateInfo() {
  if (!doc_) return;
  if (!doc_->hasSource()) {
    info_->setText(tr("No sequence. Use File ▸ Open Sequence Folder… (Ctrl+Shift+O) or drop a "
                      "folder of frames on the window."));
    return;
  }
  QString text = tr("<b>%1</b><br>%2 frames, %3 in the mosaic")
                     .arg(QString::fromStdString(doc_->folder().filename().string()).toHtmlEscaped())
                     .arg(doc_->frameCount())
                     .arg(doc_->includedCount());
  if (doc_->isLoaded()) {
    const cv::Size s = doc_->images().front().size();
    text += tr("<br>%1 × %2 px").arg(s.width).arg(s.height);
  } else {
    text += tr("<br>loading…");
  }
  if (const auto& m = doc_->mosaic()) {
    // Counted from 0 like the Reference frame option, the CLI's --reference and the exported
    // JSON's "reference"; the file name removes any doubt.
    const int ref = m->result.reference;
    const auto& frames = m->result.frames;
    const QString name = ref >= 0 && ref < static_cast<int>(frames.size())
                             ? QString::fromStdString(frames[static_cast<std::size_t>(ref)].name)
                             : QString();
    text += tr("<br>mosaic %1 × %2 px, reference frame %3 (%4)")
                .arg(m->result.median.cols)
                .arg(m->result.median.rows)
                .arg(ref)
                .arg(name.toHtmlEscaped());
  }
  info_->setText(text);
}

}  // namespace fl::ui
