#include <QtTest>
class SequenceCleanTest : public QObject { Q_OBJECT };
QTEST_MAIN(SequenceCleanTest)
#include "sequence_clean_test.moc"
